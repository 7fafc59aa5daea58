"""The jobs of one or more run directories (Hydra multiruns or single runs), read from disk.

A job is a folder with Hydra's ``.hydra/overrides.yaml`` or a ``results.json``. What the
report may use is checked here, so that no folder situation shifts the statistics
silently; every job that is not used is listed by the report with the reason:

- *failed*: a job folder without ``results.json`` (it started and did not finish);
- *missing*: asked for by the multirun's sweep, with no folder at all;
- *stale*: its ``results.json`` was written by another configuration than the job's
  own ``.hydra/config.yaml`` (an older run whose rerun failed): the hashes differ;
- *invalid*: its ``results.json`` holds a NaN or an infinity.

A folder reached through two of the given directories (``report OUT OUT/part``) is one
job, counted once. A results.json without ``scenario_seed`` is refused (``ResultsError``):
it cannot be put in a stratum, and stratum 0 would be a guess.

Every report also writes its finished jobs to ``runs.jsonl.gz`` (each job's path,
overrides, results.json and training curve), so that a committed report can be pooled
with new runs after its run folders are gone: pass the archive *file* as a root
(``report NEW OLD/runs.jsonl.gz NEWRUNS``). A folder is never read for an archive, so
rerunning a report into the folder of an earlier one does not count its jobs twice.
"""

from __future__ import annotations

import gzip
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from rl_uav.reporting.schemes import named_scheme

# override keys that never split groups: seeds are what the statistics run over; the
# rest is bookkeeping or already in the scheme's name
NOT_A_GROUP_KEY = {"seed", "+experiment", "experiment", "+algo", "algo", "graph", "train.resume", "train.progress"}


def is_seed_key(key: str) -> bool:
    return key.lstrip("+~") == "seed" or key.endswith(".seed")


@dataclass
class Job:
    path: Path
    overrides: list[str]
    results: dict | None = None
    error: str = ""  # why a job that is not ok is not used
    status: str = "ok"  # ok | failed | missing | stale | invalid
    curve: list | None = None  # [[episode, training throughput], ...]: from its tb/ (the report reads it) or an archive

    @property
    def assignments(self) -> dict[str, str]:
        return dict(o.split("=", 1) for o in self.overrides if "=" in o)

    @property
    def scheme(self) -> str:
        if self.results is not None:
            return named_scheme(self.results)
        a = self.assignments
        return a.get("+experiment") or a.get("experiment") or "unknown"


@dataclass
class RunSet:
    jobs: list[Job] = field(default_factory=list)

    @property
    def finished(self) -> list[Job]:
        return [j for j in self.jobs if j.status == "ok"]

    @property
    def unfinished(self) -> list[Job]:
        return [j for j in self.jobs if j.status != "ok"]

    def swept_keys(self) -> list[str]:
        """Override keys with more than one value over all jobs, seeds and scheme keys excepted."""
        values: dict[str, set] = {}
        for j in self.jobs:
            for k, v in j.assignments.items():
                values.setdefault(k, set()).add(v)
        swept = []
        for k in sorted(values):
            absent = any(k not in j.assignments for j in self.jobs)
            if k in NOT_A_GROUP_KEY or is_seed_key(k) or k.startswith("hydra"):
                continue
            if len(values.get(k, ())) + absent > 1:
                swept.append(k)
        return swept

    def group_of(self, job: Job, swept: list[str]) -> tuple[str, str]:
        """(scheme, the swept non-seed settings the job sets, as ``key=value, ...``; empty when it
        sets none: a job that leaves a key at its default joins the default setting)."""
        a = job.assignments
        return job.scheme, ", ".join(f"{k.lstrip('+')}={a[k]}" for k in swept if k in a)


class ResultsError(ValueError):
    """A results.json the report cannot place (one line: the file and what it lacks)."""


def _config_hash(folder: Path) -> str | None:
    """The hash training gives the job's own ``.hydra/config.yaml``, None without one."""
    cfg_file = folder / ".hydra" / "config.yaml"
    if not cfg_file.is_file():
        return None
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import config_sha256

    return config_sha256(OmegaConf.load(cfg_file))


def read_job(folder: Path, overrides: list[str]) -> Job:
    """One job folder, with its status (see the module's docstring)."""
    res_file = folder / "results.json"
    if not res_file.exists():
        return Job(folder, overrides, None, _last_log_line(folder) or "no results.json", "failed")
    from rl_uav.experiment.results import non_finite_paths

    try:
        results = json.loads(res_file.read_text())
    except ValueError as e:
        return Job(folder, overrides, None, f"results.json unreadable ({e})", "invalid")
    if "scenario_seed" not in results:
        raise ResultsError(f"{res_file}: no scenario_seed (a results.json of an older version?); rerun the job or remove it")
    own = _config_hash(folder)
    if own is not None and results.get("config_sha256") != own:
        return Job(folder, overrides, None, "results.json is of another configuration than .hydra/config.yaml (an older run?)", "stale")
    bad = non_finite_paths(results)
    if bad:
        return Job(folder, overrides, None, f"non-finite value at {', '.join(bad[:3])}", "invalid")
    return Job(folder, overrides, results)


def _last_log_line(folder: Path) -> str:
    for log in sorted(folder.glob("*.log")):
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        if lines:
            return lines[-1][-200:]
    return ""


def _expected_jobs(root: Path) -> list[frozenset] | None:
    """The override sets a basic-sweeper multirun at ``root`` launches, or None when unknown."""
    meta = root / "multirun.yaml"
    if not meta.exists():
        return None
    cfg = yaml.safe_load(meta.read_text()) or {}
    hydra = cfg.get("hydra", {})
    if "BasicSweeper" not in str(hydra.get("sweeper", {}).get("_target_", "BasicSweeper")):
        return None  # an optimiser (Optuna) chooses its jobs as it goes
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(hydra.get("overrides", {}).get("task", []))
    axes = []
    for o in parsed:
        key = o.get_key_element()
        if o.is_sweep_override():
            axes.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            axes.append([f"{key}={o.get_value_element_as_str()}"])
    return [frozenset(c) for c in itertools.product(*axes)]


ARCHIVE = "runs.jsonl.gz"


def write_archive(runs: RunSet, path: Path) -> None:
    """The finished jobs as one JSON line each, with the training curve each holds (``Job.curve``).

    No name or timestamp in the gzip header, so the same jobs give the same bytes."""
    with open(path, "wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f:
        for job in runs.finished:
            record = {"path": str(job.path.resolve()), "overrides": job.overrides, "results": job.results, "curve": job.curve}
            f.write((json.dumps(record) + "\n").encode())


def read_archive(path: Path) -> list[Job]:
    jobs = []
    with gzip.open(path, "rt") as f:
        for n, line in enumerate(f, 1):
            try:
                r = json.loads(line)
                jobs.append(Job(Path(r["path"]), list(r["overrides"]), r["results"], curve=r.get("curve")))
            except (ValueError, KeyError, TypeError) as e:
                raise ResultsError(f"{path} line {n}: not a job record of a report's archive ({e})") from None
    return jobs


def collect_runs(*roots: str | Path) -> RunSet:
    """Every job under each root, plus the sweep's jobs that never started (missing).

    A root is a folder of runs, or a report's ``runs.jsonl.gz`` (its archived jobs)."""
    runs = RunSet()
    counted: set[Path] = set()  # resolved job folders: one folder is one job, however reached
    archives = [Path(r) for r in roots if Path(r).is_file() and Path(r).name.endswith(".jsonl.gz")]
    for root in map(Path, roots):
        if root in archives:
            continue
        if not root.is_dir():
            raise FileNotFoundError(f"{root}: not a directory (nor a report's {ARCHIVE})")
        folders = {p.parent.parent for p in root.rglob(".hydra/overrides.yaml")}
        folders |= {p.parent for p in root.rglob("results.json")}
        if (root / "multirun.yaml").exists():
            folders.discard(root)  # the sweep's own .hydra is not a job
        seen = set()
        for folder in sorted(folders):
            ov_file = folder / ".hydra" / "overrides.yaml"
            overrides = list(yaml.safe_load(ov_file.read_text()) or []) if ov_file.exists() else []
            seen.add(frozenset(overrides))
            if folder.resolve() not in counted:
                counted.add(folder.resolve())
                runs.jobs.append(read_job(folder, overrides))
        for expected in _expected_jobs(root) or []:
            if expected not in seen:
                runs.jobs.append(Job(root, sorted(expected), None, "never started", "missing"))
    for archive in archives:  # after the folders: a job whose folder was given too is read from the folder
        for job in read_archive(archive):
            if job.path not in counted:
                counted.add(job.path)
                runs.jobs.append(job)
    return runs
