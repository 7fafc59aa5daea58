"""The jobs of one or more run directories (Hydra multiruns or single runs), read from disk.

A *record* is a folder with Hydra's ``.hydra/overrides.yaml`` or a ``results.json`` (or one
line of a report's archive). A *job* is what a record is of: its *setting* (the
``setting_sha256`` of its resolved configuration without the seeds and the bookkeeping,
``rl_uav.experiment.results.setting_sha256``) plus its ``seed`` and ``scenario.seed``. Two
records of one job are one run, whichever folders or archives hold them. What the report
may use is checked here, so that no folder situation shifts the statistics silently;
every job falls in exactly one category, and the ones not used are listed with the reason:

- *finished*: a results.json that agrees with the job's own ``.hydra/config.yaml``;
- *failed*: a job folder without ``results.json`` (it started and did not finish);
- *missing*: asked for by the multirun's sweep, with no folder at all;
- *stale*: its ``results.json`` was written by another configuration than the job's
  own ``.hydra/config.yaml`` (an older run whose rerun failed): the hashes differ;
- *invalid*: its ``results.json`` cannot be used: a NaN, infinity, null or non-number
  metric; a ``seed`` or ``scenario_seed`` that disagrees with its config; a Hydra job
  folder without ``.hydra/config.yaml``, or a bare results.json no other record of the job
  vouches for (its setting cannot be checked); two records of one job that disagree.

A job's category is its best record's (finished, then stale, invalid, failed); its other
records are *duplicates*, counted once. A results.json without ``scenario_seed`` is
refused (``ResultsError``): it cannot be put in a stratum, and stratum 0 would be a guess.

Every report also writes its records to ``runs.jsonl.gz`` (each record's path, overrides,
configuration, setting hash, category and reason, results.json and training curve), so that
a committed report can be rebuilt, or pooled with new runs, after its run folders are gone:
pass the archive *file* as a root (``report NEW OLD/runs.jsonl.gz NEWRUNS``). A folder is
never read for an archive, so rerunning a report into the folder of an earlier one does not
count its jobs twice.
"""

from __future__ import annotations

import functools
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
    config: dict | None = None  # its .hydra/config.yaml as written (interpolations kept)
    setting: str | None = None  # setting_sha256 of the config (or, for a bare results.json, the record's own)
    refused: dict | None = None  # the results.json of a stale or invalid record: its identity, never a table's
    duplicates: list["Job"] = field(default_factory=list)  # the job's other records, counted once
    vouched: tuple | None = None  # a bare results.json's: the key of the job with a config it is a record of

    @property
    def assignments(self) -> dict[str, str]:
        return dict(o.split("=", 1) for o in self.overrides if "=" in o)

    @property
    def scheme(self) -> str:
        record = self.results if self.results is not None else self.refused
        if record is not None and ("scheme" in record or {"algo", "graph"} <= set(record)):
            return named_scheme(record)
        a = self.assignments
        return a.get("+experiment") or a.get("experiment") or "unknown"

    @property
    def key(self) -> tuple:
        """The job's identity: (setting hash, seed, scenario seed), else its override set."""
        seeds = _seeds(self)
        if self.setting is not None and seeds is not None:
            return ("setting", self.setting, *seeds)
        return ("overrides", _override_set(self.overrides))


CATEGORIES = ("finished", "failed", "invalid", "stale", "missing")
_STATUS = {"finished": "ok"}
_PRIORITY = ("ok", "stale", "invalid", "failed", "missing")  # a job's category is its best record's


def _override_set(overrides) -> frozenset:
    return frozenset(o for o in overrides if o.partition("=")[0].lstrip("+~") not in ("train.resume", "train.progress"))


def _resolved(config: dict) -> dict:
    """A config with its interpolations resolved (a copy; resolved once per distinct config)."""
    return json.loads(_resolved_text(json.dumps(config, sort_keys=True)))


@functools.lru_cache(maxsize=4096)
def _resolved_text(config: str) -> str:
    from omegaconf import OmegaConf

    return json.dumps(OmegaConf.to_container(OmegaConf.create(json.loads(config)), resolve=True))


def _seeds(job: Job) -> tuple[int, int] | None:
    """(seed, scenario seed) of a job: its config's, else its results.json's."""
    try:
        if job.config is not None:
            c = _resolved(job.config)
            return int(c["seed"]), int(c["scenario"]["seed"])
        record = job.results if job.results is not None else job.refused
        if record is not None:
            return int(record["seed"]), int(record["scenario_seed"])
    except (KeyError, TypeError, ValueError):
        return None
    return None


@dataclass
class RunSet:
    jobs: list[Job] = field(default_factory=list)

    @property
    def finished(self) -> list[Job]:
        return [j for j in self.jobs if j.status == "ok"]

    @property
    def unfinished(self) -> list[Job]:
        return [j for j in self.jobs if j.status != "ok"]

    def counts(self) -> dict[str, int]:
        """Jobs per category (every job in exactly one), and the duplicate records counted once."""
        out = {c: sum(j.status == _STATUS.get(c, c) for j in self.jobs) for c in CATEGORIES}
        out["duplicates"] = sum(len(j.duplicates) for j in self.jobs)
        return out

    def summary(self) -> str:
        """One line: ``N jobs: a finished, b failed, c invalid, d stale, e missing; k duplicate records counted once``."""
        c = self.counts()
        line = f"{len(self.jobs)} jobs: " + ", ".join(f"{c[k]} {k}" for k in CATEGORIES)
        return line + (f"; {c['duplicates']} duplicate record{'s' * (c['duplicates'] != 1)} counted once" if c["duplicates"] else "")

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


def _bad_metrics(results: dict) -> list[str]:
    """The dotted paths of the metric values a table would read that are not finite numbers
    (NaN, infinity, null, a string, a bool), with what they hold."""
    from rl_uav.experiment.results import non_finite_paths

    bad = [f"{p} (non-finite)" for p in non_finite_paths(results)]

    def walk(prefix, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(f"{prefix}.{i}", v)
        elif value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
            bad.append(f"{prefix} ({json.dumps(value)[:20]})")

    for part in ("time_avg", "final", "train_seconds", "episodes", "per_slot_total_mbps"):
        if part in results:
            walk(part, results[part])
    return bad


def read_job(folder: Path, overrides: list[str]) -> Job:
    """One job folder, with its status (see the module's docstring)."""
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import config_sha256, setting_sha256

    cfg_file = folder / ".hydra" / "config.yaml"
    config = yaml.safe_load(cfg_file.read_text()) if cfg_file.is_file() else None
    job = Job(folder, overrides, config=config, setting=setting_sha256(config) if config is not None else None)
    res_file = folder / "results.json"
    if not res_file.exists():
        job.status, job.error = "failed", _last_log_line(folder) or "no results.json"
        return job
    try:
        results = json.loads(res_file.read_text())
    except ValueError as e:
        job.status, job.error = "invalid", f"results.json unreadable ({e})"
        return job
    if not isinstance(results, dict) or "scenario_seed" not in results:
        raise ResultsError(f"{res_file}: no scenario_seed (a results.json of an older version?); rerun the job or remove it")
    return _checked(job, results, OmegaConf, config_sha256, has_hydra=(folder / ".hydra").is_dir())


def _checked(job: Job, results: dict, OmegaConf, config_sha256, has_hydra: bool) -> Job:
    """``job`` with ``results`` and its category: the checks of a record against its config."""
    job.results = results
    bad = _bad_metrics(results)
    if job.config is None:
        job.setting = results.get("setting_sha256")
        if has_hydra:
            return _refuse(job, "invalid", "no .hydra/config.yaml: the record cannot be checked against its configuration")
        if bad:
            return _refuse(job, "invalid", f"not a number at {', '.join(bad[:3])}")
        return _refuse(job, "bare", "a bare results.json (no .hydra/config.yaml) that no record with its config vouches for: its setting cannot be checked")
    if results.get("config_sha256") != config_sha256(OmegaConf.create(job.config)):
        return _refuse(job, "stale", "results.json is of another configuration than .hydra/config.yaml (an older run?)")
    if results.get("setting_sha256", job.setting) != job.setting:
        return _refuse(job, "invalid", "setting_sha256 in results.json is not its config's (a record of another code version?)")
    seed, scenario_seed = _seeds(Job(job.path, [], config=job.config)) or (None, None)
    for key, field_, own in (("seed", "seed", seed), ("scenario_seed", "scenario.seed", scenario_seed)):
        if results.get(key) != own:
            return _refuse(job, "invalid", f"{key} {results.get(key)} in results.json, but {field_}={own} in its config")
    if bad:
        return _refuse(job, "invalid", f"not a number at {', '.join(bad[:3])}")
    return job


def _refuse(job: Job, status: str, why: str) -> Job:
    job.status, job.error = status, why
    if status in ("stale", "invalid"):
        job.refused, job.results = job.results, None  # kept for identity, never for a table
    return job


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


def _record(job: Job) -> dict:
    from rl_uav.experiment.results import RECORD_VERSION

    return {"record_version": RECORD_VERSION, "path": str(job.path.resolve()), "overrides": job.overrides, "status": job.status,
            "error": job.error, "config": job.config, "setting_sha256": job.setting,
            "results": job.results if job.results is not None else job.refused, "curve": job.curve}


def write_archive(runs: RunSet, path: Path) -> None:
    """Every record the report read, one JSON line each (each job, then its duplicate records),
    with the training curve each holds (``Job.curve``), so that the report can be rebuilt
    from the archive alone. No name or timestamp in the gzip header: the same records give
    the same bytes."""
    with open(path, "wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f:
        for job in runs.jobs:
            for record in (job, *job.duplicates):
                f.write((json.dumps(_record(record)) + "\n").encode())


def read_archive(path: Path) -> list[Job]:
    """The records of a report's archive; a record with results is checked again as a folder
    is (against its stored config), so an archive vouches for nothing a folder would not."""
    from omegaconf import OmegaConf

    from rl_uav.experiment.results import config_sha256, setting_sha256

    jobs = []
    with gzip.open(path, "rt") as f:
        for n, line in enumerate(f, 1):
            try:
                r = json.loads(line)
                config = r.get("config")
                job = Job(Path(r["path"]), list(r["overrides"]), curve=r.get("curve"), config=config,
                          setting=setting_sha256(config) if config is not None else r.get("setting_sha256"))
                status, results = r.get("status", "ok"), r["results"]
                if status in ("ok", "bare") and results is not None:
                    if "scenario_seed" not in results:
                        raise ResultsError(f"{path} line {n}: a record without scenario_seed; rerun the job or remove it")
                    job = _checked(job, results, OmegaConf, config_sha256, has_hydra=config is not None)
                else:
                    job.status, job.error, job.refused = status, r.get("error", ""), results
                jobs.append(job)
            except (ValueError, KeyError, TypeError, AttributeError) as e:
                raise ResultsError(f"{path} line {n}: not a job record of a report's archive ({e})") from None
    return jobs


def _disagree(a: dict, b: dict) -> bool:
    return any(a.get(k) != b.get(k) for k in ("time_avg", "final", "per_slot_total_mbps"))


def jobs_of(records: list[Job], expected: list[tuple[Path, frozenset]] = ()) -> RunSet:
    """The jobs of ``records`` (each record of one job folded into it, see the module's
    docstring), plus the ``(root, override set)`` jobs a sweep asked for that no record is of."""
    ok_by_config = {r.results.get("config_sha256"): r.key for r in records if r.status == "ok"}
    ok_keys = {r.key for r in records if r.status == "ok"}
    for r in records:  # a bare results.json is one of a job with a config, or it is refused
        if r.status == "bare":
            key = ok_by_config.get(r.results.get("config_sha256"))
            if key is None and r.key in ok_keys:
                key = r.key
            if key is not None:
                r.vouched = key
            else:
                _refuse(r, "invalid", r.error)
    groups: dict[tuple, list[Job]] = {}
    for r in records:
        groups.setdefault(r.vouched or r.key, []).append(r)
    runs = RunSet()
    for key, group in groups.items():
        ranked = sorted(group, key=lambda r: _PRIORITY.index(r.status) if r.status in _PRIORITY else len(_PRIORITY))
        main = ranked[0]
        main.duplicates = [r for r in group if r is not main]
        if main.status == "ok":
            other = next((r for r in main.duplicates if r.status == "ok" and _disagree(main.results, r.results)), None)
            if other is not None:
                _refuse(main, "invalid", f"its records disagree ({main.path} and {other.path}): which is the run?")
        runs.jobs.append(main)
    by_overrides = {_override_set(j.overrides): j for j in runs.jobs if j.overrides}
    for j in list(runs.jobs):  # a failed folder of a job that finished elsewhere is one of its records
        target = by_overrides.get(_override_set(j.overrides))
        if j.status == "failed" and j.key[0] == "overrides" and target is not None and target is not j and target.status == "ok":
            target.duplicates.append(j)
            runs.jobs.remove(j)
    flats = [(r, _flat_config(r.config) if r.config is not None else None) for j in runs.jobs for r in (j, *j.duplicates)] if expected else []
    for root, want in expected:
        if _override_set(want) in by_overrides or _stands_for(flats, root, want):
            continue
        runs.jobs.append(Job(root, sorted(want), None, "never started", "missing"))
    return runs


def _flat_config(config: dict) -> dict:
    out = {}

    def walk(prefix, node):
        for k, v in node.items():
            if isinstance(v, dict):
                walk(f"{prefix}{k}.", v)
            else:
                out[f"{prefix}{k}"] = v

    walk("", _resolved(config))
    return out


def _is_of(job: Job, want: dict[str, str], flat: dict | None) -> bool:
    """Whether ``job``'s config (``flat``: flattened, resolved; else, for a bare results.json,
    its record) is the job the assignments ``want`` (a sweep's ``key=value`` overrides) ask for."""
    if flat is None:
        record = job.results if job.results is not None else job.refused
        if record is None or job.overrides:
            return False
        got = {"+experiment": record.get("scheme"), "seed": record.get("seed"), "scenario.seed": record.get("scenario_seed")}
        return all(str(got[k]) == v for k, v in want.items() if k in got)
    for key, value in want.items():
        k = key.lstrip("+~")
        if k == "experiment":
            have = flat.get("scheme")
        elif k in flat:
            have = flat[k]
        elif f"{k}.name" in flat:  # a config group (graph=kmeans)
            have = flat[f"{k}.name"]
        else:
            return False
        if have != yaml.safe_load(value) and str(have) != value:
            return False
    return True


def _stands_for(records: list[tuple[Job, dict | None]], root: Path, want: frozenset) -> bool:
    """Whether a record under ``root`` (``(record, its flattened config)``) whose overrides do not
    say so is of the job ``want`` asks for (its overrides.yaml misses a setting, or it is a bare
    results.json)."""
    a = dict(o.split("=", 1) for o in want if "=" in o)
    return any(root in j.path.parents and _is_of(j, a, flat) for j, flat in records)


def collect_runs(*roots: str | Path) -> RunSet:
    """Every job under each root, plus the sweep's jobs that never started (missing).

    A root is a folder of runs, or a report's ``runs.jsonl.gz`` (its archived records)."""
    records: list[Job] = []
    expected: list[tuple[Path, frozenset]] = []
    counted: set[Path] = set()  # resolved record folders: one folder is one record, however reached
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
                records.append(read_job(folder, overrides))
        expected += [(root, e) for e in _expected_jobs(root) or [] if e not in seen]
    for archive in archives:  # after the folders: a record whose folder was given too is read from the folder
        for job in read_archive(archive):
            if job.status == "missing":
                expected.append((job.path, frozenset(job.overrides)))
            elif job.path not in counted:
                counted.add(job.path)
                records.append(job)
    return jobs_of(records, expected)
