"""What each scheme costs as the fleet grows: N = 3, 5, 10, 20 UAVs, users and waypoints scaled with N.

    python experiments/bench/bench_fleet.py                      # every scheme, every size (about 15 minutes on 2 cores)
    python experiments/bench/bench_fleet.py --schemes ra_qagc,vdn --sizes 3,10

Sizes (users per km^2 about constant beyond the paper's): N = 3 the paper scenario
(K = 100, M = 100, 1 km^2); N = 5 K = 500, M = 250 on 2 km x 2 km; N = 10 ``+preset=scale``
(K = 1000, M = 500, 3 km x 3 km); N = 20 ``+preset=scale20`` (K = 2000, M = 1000, 4 km x 4 km).
Each (scheme, N) runs in a fresh process, composed exactly as ``python -m rl_uav.train`` would
compose it, and reports: stage 1 (the scheme's own graph, no cache), the setup (construction
and one warm-up batch; static_best's search over deployments happens there), training seconds per
episode (over ``--episodes`` episodes after one warm-up batch), the greedy evaluation's
env-steps per second, and the process's peak resident memory. A scheme that refuses a size
says why in one line. The last table fits log(cost) = a + b log(N) per scheme: b is the
polynomial exponent; a cost growing exponentially in N shows as a b that grows with N
(the local slopes are printed too).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = {
    3: [],
    5: ["scenario.num_uavs=5", "scenario.num_users=500", "scenario.area_m=2000", "scenario.num_hotspots=5", "scenario.hotspot_sigma_m=150",
        "channel.interference=co_channel", "graph.n0=2000", "graph.n_cand=500", "graph.m=250", "graph.compute_optimum=false"],
    10: ["+preset=scale"],
    20: ["+preset=scale20"],
}
SCHEMES = ["ra_qagc", "gc_kmeans", "random", "kmeans", "static_ra_qagc", "static_best", "tracker", "vdn", "igcvis", "jutap"]
# the tracker one slot ahead, as the comparison at scale runs it (its default 10-slot plan costs hours at N = 10)
SCHEME_OVERRIDES = {"tracker": ["algo.horizon=1"]}


def one(scheme: str, n: int, episodes: int) -> dict:
    """Measure one (scheme, N) in this process."""
    import torch
    from hydra import compose, initialize_config_module

    from rl_uav.condensation import condense
    from rl_uav.errors import ConfigError
    from rl_uav.experiment.cli import typed
    from rl_uav.experiment.configs import EvalConfig, TrainConfig, register
    from rl_uav.experiment.evaluation import eval_rollouts, policy_evaluation
    from rl_uav.experiment.loop import train
    from rl_uav.experiment.training import Task
    from rl_uav.learners import LEARNERS
    from rl_uav.physics import make_scenario
    from rl_uav.planners import PLANNERS, without_hop_limit

    torch.set_num_threads(1)
    register()
    with initialize_config_module(config_module="rl_uav.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"+experiment={scheme}", *SIZES[n], *SCHEME_OVERRIDES.get(scheme, []), "graph.cache_dir=null"])
    out = {"scheme": scheme, "N": n}
    try:
        scenario = make_scenario(typed(cfg.scenario, "scenario"))
        channel = typed(cfg.channel, "channel")
        graph_cfg = typed(cfg.graph, "graph", num_uavs=scenario.cfg.num_uavs)
        algo_cfg = typed(cfg.algo, "algo")
        out["K"], out["M"] = scenario.num_users, graph_cfg.m
        t = time.perf_counter()
        graph, _ = condense(scenario, channel, graph_cfg)
        out["stage1_s"] = time.perf_counter() - t
        planner = PLANNERS.get(algo_cfg.name)
        if planner is not None and not planner.hop_limited:
            graph = without_hop_limit(graph)
        task = Task(scenario, channel, graph)
        t = time.perf_counter()
        learner = planner(algo_cfg, task, 0) if planner else LEARNERS[algo_cfg.name](algo_cfg, task.env_info(), 0)
        num_envs = int(cfg.train.num_envs)
        env = task.env(num_envs, 0, **learner.env_options())
        # construction and one warm-up batch (a planner's search, static_best's, runs at the collector's
        # first policy call), then the timed episodes (the learner's real schedule is not followed: a cost)
        progress = train(learner, env, TrainConfig(episodes=num_envs, num_envs=num_envs, progress=False), log=lambda *a: None)
        out["setup_s"] = time.perf_counter() - t
        t = time.perf_counter()
        tc = TrainConfig(episodes=episodes, num_envs=num_envs, progress=False)
        progress = train(learner, env, tc, log=lambda *a: None)
        out["train_s_per_episode"] = (time.perf_counter() - t) / max(progress.episodes, 1) if progress.episodes else 0.0
        ev = EvalConfig(fading_draws=8, starts=8)
        t = time.perf_counter()
        policy_evaluation(task, learner, ev, 0)
        dt = time.perf_counter() - t
        out["eval_steps_per_s"] = eval_rollouts(task, ev) * scenario.cfg.horizon / dt
    except ConfigError as e:
        out["refused"] = str(e).splitlines()[0]
    except torch.OutOfMemoryError:
        out["refused"] = "out of memory"
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def slope(xs, ys) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--schemes", default=",".join(SCHEMES))
    p.add_argument("--sizes", default="3,5,10,20")
    p.add_argument("--episodes", type=int, default=40, help="timed training episodes per (scheme, N)")
    p.add_argument("--table", nargs="+", type=Path, metavar="JSONL", help="only print the tables of rows written before with --out")
    p.add_argument("--one", nargs=2, metavar=("SCHEME", "N"), help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help="also write the rows as JSON lines here")
    p.add_argument("--timeout", type=float, default=600, help="seconds per (scheme, N) before it is reported as not measured")
    args = p.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.episodes)))
        return
    if args.table:  # the last row of each (scheme, N) wins: a rerun replaces an earlier measurement
        rows = {(r["scheme"], r["N"]): r for f in args.table for r in map(json.loads, f.read_text().splitlines())}
        table(sorted(rows.values(), key=lambda r: (SCHEMES.index(r["scheme"]) if r["scheme"] in SCHEMES else 99, r["N"])))
        return
    import torch

    print(f"torch {torch.__version__}, one thread per process; training over {args.episodes} episodes after one warm-up batch")
    rows = []
    for scheme in args.schemes.split(","):
        for n in map(int, args.sizes.split(",")):
            try:
                r = subprocess.run([sys.executable, __file__, "--one", scheme, str(n), "--episodes", str(args.episodes)],
                                   capture_output=True, text=True, timeout=args.timeout, env=dict(os.environ, OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore"))
            except subprocess.TimeoutExpired:
                row = {"scheme": scheme, "N": n, "refused": f"not measured: over --timeout {args.timeout:g} s"}
            else:
                line = r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else None
                row = json.loads(line) if line else {"scheme": scheme, "N": n, "refused": f"crashed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}"}
            rows.append(row)
            print(json.dumps(row), flush=True)
            if args.out:
                with args.out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
    table(rows)


def table(rows: list[dict]) -> None:
    cols = [("stage1_s", "stage 1 [s]"), ("train_s_per_episode", "train [s/episode]"), ("setup_s", "setup [s]"), ("eval_steps_per_s", "eval [env-steps/s]"), ("peak_rss_mb", "peak RSS [MB]")]
    print(f"\n{'scheme':<16}{'N':>4}{'K':>6}{'M':>6} | " + " | ".join(f"{h:>18}" for _, h in cols))
    for r in rows:
        if "refused" in r:
            print(f"{r['scheme']:<16}{r['N']:>4}{'':>12} | refused ({r['refused']})")
            continue
        print(f"{r['scheme']:<16}{r['N']:>4}{r['K']:>6}{r['M']:>6} | " + " | ".join(f"{r[c]:>18.4g}" if c in r else f"{'-':>18}" for c, _ in cols))
    print(f"\nfitted exponent b of cost ~ N^b (local slopes between sizes in brackets)")
    for scheme in dict.fromkeys(r["scheme"] for r in rows):
        ok = [r for r in rows if r["scheme"] == scheme and "refused" not in r]
        if len(ok) < 2:
            continue
        ns = [r["N"] for r in ok]
        parts = []
        costs = {"stage 1": lambda r: r.get("stage1_s"), "train/episode": lambda r: r.get("train_s_per_episode"),
                 "setup": lambda r: r.get("setup_s"), "eval/step": lambda r: 1.0 / r["eval_steps_per_s"] if r.get("eval_steps_per_s") else None}
        for h, cost in costs.items():
            have = [(r["N"], cost(r)) for r in ok if cost(r) is not None]
            if len(have) < 2 or (h != "eval/step" and max(y for _, y in have) < (1.0 if h == "setup" else 1e-3)):
                continue  # not measured, or nothing to speak of (a setup under a second, a cost under a millisecond)
            xs, ys = [n for n, _ in have], [max(y, 1e-9) for _, y in have]
            local = [math.log(ys[i + 1] / ys[i]) / math.log(xs[i + 1] / xs[i]) for i in range(len(xs) - 1)]
            parts.append(f"{h}: {slope(xs, ys):.2f} [{', '.join(f'{s:.2f}' for s in local)}]")
        print(f"{scheme:<16}" + "; ".join(parts) + f"  (N = {', '.join(map(str, ns))})")


if __name__ == "__main__":
    main()
