"""One record per finished run: what a score needs, with its task's name, hash and suite version.

Records are read from run dirs (``results.json`` beside ``.hydra/config.yaml``) and kept as
JSON lines (``runs.jsonl.gz``), so a leaderboard carries every run it was made from and
anyone can pool new seeds without the old folders.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from omegaconf import OmegaConf

from rl_uav.errors import ConfigError
from rl_uav.reporting.schemes import named_scheme

#: what identifies a run: the same key twice is the same run (the later record wins)
KEY = ("task_hash", "scheme", "scenario_seed", "seed")


class PoolRefused(ConfigError):
    """Records of one task made under different task settings."""


def read_run(run: Path) -> tuple[dict, dict] | None:
    """(results.json, resolved config) of a finished run dir, or None when it is not finished."""
    results, config = run / "results.json", run / ".hydra" / "config.yaml"
    if not results.is_file() or not config.is_file():
        return None
    try:
        res = json.loads(results.read_text())
    except ValueError:
        return None
    return res, OmegaConf.load(config)


def record(run: Path, res: dict, suite: str, task: str, task_hash: str, graph: str) -> dict:
    """The run's record. wall_seconds: from the job's start (its config written) to its results."""
    ta = res["time_avg"]
    wall = (run / "results.json").stat().st_mtime - (run / ".hydra" / "config.yaml").stat().st_mtime
    return {"suite": suite, "task": task, "task_hash": task_hash, "scheme": named_scheme(res), "algo": res["algo"],
            "graph": graph, "scenario_seed": int(res["scenario_seed"]), "seed": int(res["seed"]),
            "episodes": int(res["episodes"]), "utility": float(ta["utility"]), "total_mbps": float(ta["total_mbps"]),
            "priority_mbps": float(ta["priority_mbps"]), "train_seconds": round(float(res["train_seconds"]), 3),
            "wall_seconds": round(max(wall, float(res["train_seconds"])), 3), "config_sha256": res.get("config_sha256")}


def merge(*record_sets) -> list[dict]:
    """Records of every set, one per run (by KEY; a later set's record replaces an earlier one's), sorted."""
    by = {}
    for records in record_sets:
        for r in records:
            by[tuple(r[k] for k in KEY)] = r
    return sorted(by.values(), key=lambda r: (r["task"], r["scheme"], r["scenario_seed"], r["seed"], r["task_hash"]))


def check_poolable(records: list[dict]) -> None:
    """Refuse, in one line naming both hashes, records of one task made under different settings."""
    seen: dict[str, str] = {}
    for r in records:
        h = seen.setdefault(r["task"], r["task_hash"])
        if h != r["task_hash"]:
            raise PoolRefused(f"task {r['task']}", f"has results of two different settings (task hash {h} and {r['task_hash']}): "
                              "they are not pooled; score them under their own suite versions")


def write_jsonl_gz(path: Path, records: list[dict]) -> None:
    """Byte-for-byte reproducible: no timestamp or file name in the gzip header."""
    from rl_uav.atomic import atomic_write

    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: Path(tmp).write_bytes(gzip.compress(text, mtime=0)))


def read_jsonl_gz(path: Path) -> list[dict]:
    if not Path(path).is_file():
        return []
    try:
        return [json.loads(line) for line in gzip.decompress(Path(path).read_bytes()).decode().splitlines() if line.strip()]
    except (OSError, ValueError) as e:
        raise ConfigError("runs", f"must be a gzip of JSON lines ({type(e).__name__})", str(path)) from None
