"""``python -m rl_uav.benchmark +experiment=NAME suite=v2 budget=full|smoke``: one scheme, one score.

Runs every task x reported scenario seed x learning seed of the scheme (``+algo=NAME``: a
learner with no experiment config, on the task's reference graph) through
``python -m rl_uav.train -m`` (any Hydra launcher: ``launcher=[hydra/launcher=local]``), and
the normalisers (random legal moves, static_best) on the same seeds, each job once: runs
already in the store, a committed leaderboard or ``imports`` with the same task hash are
reused. Then writes the scorecard (``scorecard.md``/``.json``, ``profile.png``, ``tb/``)
and prints one JSON line.

    python -m rl_uav.benchmark +experiment=ra_qagc suite=v2 budget=smoke
    python -m rl_uav.benchmark +algo=my_learner suite=v2 budget=full launcher=[hydra/launcher=local]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rl_uav.benchmark import jobs, records, scorecard
from rl_uav.benchmark.imports import import_runs
from rl_uav.benchmark.score import scheme_id as scheme_row
from rl_uav.benchmark.suite import CITY_MAP, NORMALISERS, YARDSTICKS, Suite, allowed_graph, compose_train, parse_suite, task_hash, task_row
from rl_uav.errors import ConfigError, check_choice, check_range
from rl_uav.experiment.cli import hydra_app

#: what the command line's scheme arguments become (the benchmark composes no scheme itself:
#: each task's jobs compose it with the task's overrides)
ALIASES = {"+experiment": "scheme", "experiment": "scheme", "+algo": "learner", "algo": "learner"}


def rewrite_argv(argv: list[str]) -> list[str]:
    out = []
    for a in argv:
        key, eq, value = a.partition("=")
        out.append(f"{ALIASES[key]}={value}" if eq and key in ALIASES else a)
    return out


def chosen_scheme(cfg: DictConfig) -> jobs.Scheme | None:
    """The scheme to run, or None for ``row=NAME``: a row whose runs were made elsewhere."""
    if cfg.row is not None:
        if cfg.scheme is not None or cfg.learner is not None:
            raise ConfigError("row", "scores runs made elsewhere: give it alone, without +experiment or +algo", cfg.row)
        return None
    if (cfg.scheme is None) == (cfg.learner is None):
        raise ConfigError("scheme", "must be given once: +experiment=NAME (conf/experiment/), +algo=NAME, or row=NAME (runs made elsewhere)")
    return jobs.Scheme(str(cfg.scheme), "experiment") if cfg.scheme is not None else jobs.Scheme(str(cfg.learner), "algo")


def scheme_id(task, scheme: jobs.Scheme, overrides: list[str]) -> str:
    """The row name its records will carry (``named_scheme`` of its results, a yardstick by its name)."""
    from rl_uav.reporting.schemes import named_scheme

    if scheme.kind == "experiment" and scheme.name in YARDSTICKS:
        return scheme.label
    cfg = compose_train(overrides)
    return named_scheme({"scheme": cfg.get("scheme"), "algo": str(cfg.algo.name), "graph": str(cfg.graph.name), "eval_policy": str(cfg.eval.policy)})


def plan(suite: Suite, scheme: jobs.Scheme | None, references: bool) -> list[dict]:
    """Every (task, scheme) group to run: its overrides, row name and seed pairs (all checked
    before anything runs); ``scheme`` None: the normalisers (and references) only."""
    groups = []
    for task in suite.tasks:
        h = task_hash(task)
        names = [*NORMALISERS, *(YARDSTICKS if references else ())]
        members = [jobs.Scheme(n, "experiment") for n in names]
        # in a city: the unit (static_best given the city) always, the other city-given planners as references
        members += [jobs.Scheme(n, "experiment", city_map=True) for n in task.map_yardsticks
                    if references or f"{n}{CITY_MAP}" == task.unit]
        members = list(dict.fromkeys([*members, *([scheme] if scheme is not None else [])]))
        for s in members:
            overrides = jobs.job_overrides(task, s)
            groups.append({"task": task, "hash": h, "scheme": s, "overrides": overrides, "id": scheme_id(task, s, overrides),
                           "pairs": [(a, b) for a in task.scenario_seeds for b in task.learning_seeds]})
    return groups


def batches(groups: list[dict], known: set) -> list[tuple[list[dict], list]]:
    """The groups' missing jobs as launches: the named schemes of one task that share every
    override but their ``+experiment`` choice, and miss the same seed pairs, go in one sweep."""
    by: dict = {}
    for g in groups:
        missing = [p for p in g["pairs"] if (g["hash"], g["id"], *p) not in known]
        if missing:
            rest = tuple(o for o in g["overrides"] if not o.startswith("+experiment="))
            by.setdefault((g["hash"], g["scheme"].kind, rest, tuple(missing)), []).append(g)
    out = []
    for (_, kind, rest, missing), members in by.items():
        # a sweep over +experiment composes its first config without one, so an algo.* override
        # (the yardsticks' settings) has no algo to set: those schemes run one sweep each
        if kind == "experiment" and len(members) > 1 and not any(o.startswith("algo.") for o in rest):
            out.append((members, list(missing)))
        else:
            out += [([g], list(missing)) for g in members]
    return out


def run_groups(groups: list[dict], known: set, store: Path, launcher: list[str], progress: bool, workers: int = 1) -> None:
    from tqdm import tqdm

    todo = batches(groups, known)
    total = sum(len(members) * len(missing) for members, missing in todo)
    bar = tqdm(total=total, desc="benchmark jobs", unit="job", disable=not progress or total == 0, file=sys.stderr)
    sweeps, expected = [], []
    for members, missing in todo:
        task_dir = store / members[0]["hash"]
        if len(members) > 1:
            overrides, subdir = jobs.merged([g["overrides"] for g in members]), jobs.SCHEME_SUBDIR
        else:
            overrides, subdir = members[0]["overrides"], f"{members[0]['scheme'].label}/{jobs.SUBDIR}"
        sweeps += [jobs.sweep_argv(overrides, task_dir, subdir, ss, ls, launcher) for ss, ls in jobs.sweeps(missing)]
        expected += [jobs.run_dir(store, g["hash"], g["scheme"], s, l) / "results.json" for g in members for s, l in missing]

    def poll():
        bar.update(sum(p.is_file() for p in expected) - bar.n)

    jobs.launch(sweeps, store / "benchmark.log", on_poll=poll, workers=workers)
    bar.close()


def collect(suite: Suite, store: Path) -> list[dict]:
    """The records of every finished run in the store under this suite's task hashes (any scheme)."""
    out = []
    for task in suite.tasks:
        h = task_hash(task)
        for results in sorted((store / h).glob("*/s*_l*/results.json")):
            got = records.read_run(results.parent)
            if got is not None:
                out.append(records.record(results.parent, got[0], suite.version, task.name, h, allowed_graph(task, got[1])))
    return out


def leaderboard_records(root: Path) -> list[dict]:
    """Every committed leaderboard's runs (any suite version: a task whose hash is unchanged reuses them)."""
    return records.merge(*[records.read_jsonl_gz(p) for p in sorted(root.glob("*/runs.jsonl.gz"))]) if root.is_dir() else []


@hydra_app("benchmark")
def main(cfg: DictConfig) -> None:
    check_choice("budget", cfg.budget, ["full", "smoke"])
    workers = cfg.workers
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise ConfigError("workers", "must be a whole number in [1, 64]", workers)
    check_range("workers", workers, 1, 64)
    smoke = cfg.budget == "smoke"
    scheme = chosen_scheme(cfg)
    suite = parse_suite(OmegaConf.to_container(cfg.suite, resolve=True), smoke)
    if cfg.tasks:
        suite = Suite(suite.version, tuple(suite.task(str(t)) for t in cfg.tasks))
    store, board = Path(cfg.store), Path(cfg.leaderboard)
    groups = plan(suite, scheme, bool(cfg.references))
    tasks = [task_row(t) for t in suite.tasks]
    imported = import_runs([Path(p) for p in cfg.imports], suite) if cfg.imports else []
    known_records = records.merge(leaderboard_records(board), imported)
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    known = {(r["task_hash"], scheme_row(r, ref), r["scenario_seed"], r["seed"]) for r in known_records}
    try:
        if cfg.run:
            run_groups(groups, known, store, list(cfg.launcher), bool(cfg.progress), workers)
    except jobs.JobFailed as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    except jobs.Stopped as e:
        print(str(e), file=sys.stderr)
        sys.exit(e.status)
    mine = collect(suite, store)
    pooled = records.merge(known_records, mine)
    focus = str(cfg.row) if scheme is None else next(g["id"] for g in groups if g["scheme"] == scheme)
    card = scorecard.build(pooled, tasks, suite.version, smoke=smoke, focus=focus)
    if focus not in card["rows"]:
        field = "row" if scheme is None else "scheme"
        raise ConfigError(field, f"{focus} has no scored run in the store, imports or leaderboard (no runs, or no normaliser runs for its seeds?)")
    out = Path(cfg.out) if cfg.out else store / "scorecards" / f"{suite.version}-{cfg.budget}" / (focus if scheme is None else scheme.label)
    path = scorecard.write(card, out, focus)
    if cfg.publish and not smoke:
        from rl_uav.benchmark import leaderboard

        hashes = {t["hash"] for t in tasks}
        leaderboard.publish(board / suite.version, [r for r in pooled if r["task_hash"] in hashes], suite.version)
    row = card["rows"][focus]
    agg = row["aggregate"]

    def num(x):
        return None if x is None or (isinstance(x, float) and math.isnan(x)) else round(x, 4)

    print(json.dumps({"scheme": focus, "suite": suite.version, "budget": cfg.budget, "comparable": not smoke,
                      "aggregate_iqm": num(agg["iqm"]), "low": num(agg["low"]), "high": num(agg["high"]), "runs": agg["n"],
                      "provisional": row["provisional"], "tasks": {t: num(c["iqm"]) for t, c in row["tasks"].items()},
                      "scorecard": str(path)}))


if __name__ == "__main__":
    sys.argv = rewrite_argv(sys.argv)
    main()
