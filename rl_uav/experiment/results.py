"""results.json and what goes to the logger at the end of a run."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rl_uav.atomic import atomic_write
from rl_uav.errors import non_finite


def write_json_atomic(path: Path, obj) -> None:
    # allow_nan=False: a NaN or infinity is refused here, never written as a bare NaN token
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(obj, indent=2, allow_nan=False)))


#: the format of results.json (and of a report's archive records): 1 had no ``setting_sha256``
#: and no ``record_version``; 2 adds both (every key of 1 kept)
RECORD_VERSION = 2

#: bookkeeping that changes no result: how a run is resumed and shown, where it logs and caches
BOOKKEEPING = ("train.resume", "train.progress", "logger", "graph.cache_dir", "hydra")
#: the seeds a setting is run over: a job is its setting plus these
SEED_KEYS = ("seed", "scenario.seed")


def config_sha256(cfg: DictConfig) -> str:
    """The whole resolved configuration but its bookkeeping (resume, progress bar): same hash, same job."""
    resolved = OmegaConf.to_container(cfg, resolve=True)
    resolved["train"] = {k: v for k, v in resolved["train"].items() if k not in ("resume", "progress")}
    return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()


def _drop(tree: dict, dotted: str) -> None:
    *parents, leaf = dotted.split(".")
    for p in parents:
        tree = tree.get(p)
        if not isinstance(tree, dict):
            return
    tree.pop(leaf, None)


def setting_sha256(cfg) -> str:
    """The hash of a job's *setting*: its resolved configuration without the seeds
    (``SEED_KEYS``) and the bookkeeping (``BOOKKEEPING``), so the jobs of one setting over
    any seeds share it. ``cfg`` is a DictConfig or the dict of a ``.hydra/config.yaml``
    (unresolved: interpolations kept); a value that only follows a seed (``graph.seed:
    ${seed}``) is set from a placeholder, the same for every seed, so it splits nothing."""
    tree = OmegaConf.to_container(cfg, resolve=False) if isinstance(cfg, DictConfig) else json.loads(json.dumps(cfg))
    tree.pop("hydra", None)
    if "seed" in tree:
        tree["seed"] = "<seed>"
    if isinstance(tree.get("scenario"), dict) and "seed" in tree["scenario"]:
        tree["scenario"]["seed"] = "<scenario.seed>"
    resolved = OmegaConf.to_container(OmegaConf.create(tree), resolve=True)
    for key in (*SEED_KEYS, *BOOKKEEPING):
        _drop(resolved, key)
    return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()


def non_finite_paths(obj) -> list[str]:
    """The dotted paths of every NaN or infinite number in a JSON-like object (lists by index)."""
    return [path for path, _ in non_finite(obj)]


class NonFiniteResults(RuntimeError):
    """A run ended with a NaN or infinite metric (a diverged learner, a broken channel)."""


def check_finite_results(results: dict) -> None:
    bad = non_finite_paths(results)
    if bad:
        more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
        raise NonFiniteResults(f"results: non-finite value at {', '.join(bad[:3])}{more}; results.json not written")


def flat_config(cfg: DictConfig) -> dict:
    """Dotted keys, TensorBoard-HParams-able values (None -> "None")."""
    out = {}

    def walk(prefix, node):
        for k, v in node.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(key + ".", v)
            elif isinstance(v, (bool, int, float, str)):
                out[key] = v
            else:
                out[key] = str(v)

    walk("", OmegaConf.to_container(cfg, resolve=True))
    return out


def log_final(logger, cfg: DictConfig, results: dict) -> None:
    metrics = {}
    for part in ("time_avg", "final"):
        for k, v in results[part].items():
            if k != "per_user_mbps":
                metrics[f"hparam/{part}/{k}"] = v
                logger.log_scalar(f"eval/{part}/{k}", v, step=results["episodes"])
    metrics["hparam/train_seconds"] = results["train_seconds"]
    # run_name "." keeps the hparams next to the scalars, so HParams lists one row per run
    logger.experiment.add_hparams(flat_config(cfg), metrics, run_name=".")
