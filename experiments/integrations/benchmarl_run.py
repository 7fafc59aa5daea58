"""BenchMARL's algorithms on rl_uav's suite tasks, scored like any scheme (run it in the
BenchMARL venv: experiments/integrations/benchmarl_venv.sh).

    python experiments/integrations/benchmarl_run.py --algo mappo --task paper --store benchmark_runs
    python experiments/integrations/benchmarl_run.py --algo mappo,qmix --task paper,migration --budget smoke --store DIR

Each (algorithm, task, reported seed pair) trains for the task's budget in env steps with
BenchMARL's default hyperparameters and is scored by rl_uav's protocol into ``--store``
(``rl_uav.integrations.benchmarl.train_and_score``); finished jobs are skipped. Then, in
rl_uav's own venv: ``python -m rl_uav.benchmark row=benchmarl_mappo run=false store=DIR``
(``publish=true`` to put the row on the leaderboard). ``--pairs`` limits the seed pairs
(``0:0,1:0``: scenario seed 0 and 1, learning seed 0).
"""

from __future__ import annotations

import argparse
import json


def main(argv=None) -> list[dict]:
    from rl_uav.benchmark.suite import load_suite
    from rl_uav.integrations.benchmarl import ALGORITHMS, train_and_score
    from rl_uav.integrations.factory import SUITE

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="mappo", help="comma-separated: " + ", ".join(ALGORITHMS))
    p.add_argument("--task", default="paper", help="comma-separated suite tasks")
    p.add_argument("--budget", choices=("full", "smoke"), default="full")
    p.add_argument("--store", default="benchmark_runs")
    p.add_argument("--pairs", default=None, help="scenario_seed:seed,... (default: every reported pair of the task)")
    p.add_argument("--envs", type=int, default=20, help="episodes per collected batch (rl_uav's train.num_envs)")
    a = p.parse_args(argv)
    algos, tasks = a.algo.split(","), a.task.split(",")
    bad = [x for x in algos if x not in ALGORITHMS]
    if bad:
        p.error(f"--algo must be among {', '.join(ALGORITHMS)}; got {', '.join(bad)}")
    suite = load_suite(SUITE, smoke=a.budget == "smoke")
    names = [t.name for t in suite.tasks]
    if any(t not in names for t in tasks):
        p.error(f"--task must be among {', '.join(names)}")
    out = []
    for task in tasks:
        t = suite.task(task)
        pairs = ([tuple(int(x) for x in pair.split(":")) for pair in a.pairs.split(",")] if a.pairs
                 else [(s, l) for s in t.scenario_seeds for l in t.learning_seeds])
        for algo in algos:
            for s, l in pairs:
                res = train_and_score(algo, task, s, l, a.store, budget=a.budget, num_envs=a.envs)
                row = {"algo": algo, "task": task, "scenario_seed": s, "seed": l, "utility": res["time_avg"]["utility"],
                       "total_mbps": res["time_avg"]["total_mbps"], "train_seconds": round(res["train_seconds"], 1)}
                print(json.dumps(row), flush=True)
                out.append(row)
    return out


if __name__ == "__main__":
    main()
