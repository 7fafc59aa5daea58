"""Importing finished runs made outside the benchmark (e.g. a multirun of the paper's
comparison), by task hash: a run belongs to a task when its resolved config has the
task's scenario (seed aside), channel, evaluation protocol and budget in env steps, on
one of the task's graphs, with reported seeds. Anything else is not imported."""

from __future__ import annotations

from pathlib import Path

from rl_uav.benchmark.records import read_run, record
from rl_uav.benchmark.suite import Suite, allowed_graph, env_key, task_config, task_hash


def import_runs(folders: list[Path], suite: Suite) -> list[dict]:
    keys = [(t, task_hash(t), env_key(task_config(t))) for t in suite.tasks]
    out = []
    for folder in folders:
        for results in sorted(Path(folder).rglob("results.json")):
            got = read_run(results.parent)
            if got is None:
                continue
            res, cfg = got
            if "algo" not in cfg:
                continue
            mine = env_key(cfg)
            for task, h, key in keys:
                if key != mine or int(cfg.scenario.seed) not in task.scenario_seeds or int(cfg.seed) not in task.learning_seeds:
                    continue
                if str(cfg.algo.name) == "tracker" and any(cfg.algo.get(k) != v for k, v in task.yardsticks.get("tracker", {}).items()):
                    continue  # a yardstick at other settings than the task's
                graph = allowed_graph(task, cfg)
                if graph is not None:
                    out.append(record(results.parent, res, suite.version, task.name, h, graph))
    return out
