"""How the cost grows with the users K, the UAVs N and the waypoints M, and what densification buys.

    python experiments/bench/bench_scale.py                 # both tables (a few minutes on 2 cores)
    python experiments/bench/bench_scale.py --only cost     # or: --only densification

Table 1 (log-log): seconds per channel evaluation (one deployment, all K users, Rayleigh),
per env step (B = 64 parallel envs), per stage 1 (RA-QAGC with 4 chains x 500 iterations,
N_cand = M / 2) and per IQL episode batch (B = 20 envs, 50 slots, online updates), as one
of K, N, M grows with the others at their base value (K = 100, N = 3, M = 100); the fitted
exponent is the slope of log(time) on log(size).

Table 2: K = 1000 users on the paper's 1 km^2 (hotspots), UAVs at the K-means centroids,
N from 3 to 20: total throughput and outage under ``inter_cell`` (every other-cell user
interferes at full power) and ``co_channel`` (each other cell adds the mean power of its
users: one co-channel transmitter per cell and resource block).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.experiment.configs import EvalConfig, TrainConfig
from rl_uav.experiment.evaluation import evaluate_deployment
from rl_uav.experiment.loop import train
from rl_uav.experiment.training import Task
from rl_uav.learners import LEARNERS
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario, rayleigh_fading, uplink_rates

from bench_channel import rate_per_s  # a sibling script: run as a script, its own folder is importable

BASE = {"K": 100, "N": 3, "M": 100}
SIZES = {"K": [100, 1000, 10000], "N": [3, 10, 30], "M": [100, 500, 2000]}  # the scale preset and beyond
STAGE1 = {"chains": 4, "i_max": 500, "compute_optimum": False, "cache_dir": None}


def timed(fn, repeat: int = 3) -> float:
    """Best-of-``repeat`` seconds per call, after a warm-up (bench_channel's timer)."""
    return 1.0 / rate_per_s(fn, 1, repeat)


def costs(k: int, n: int, m: int) -> dict[str, float]:
    sc = make_scenario(ScenarioConfig(num_users=k, num_uavs=n, seed=0))
    ch = ChannelConfig()
    g = torch.Generator().manual_seed(0)
    uav = torch.rand(n, 2, generator=g) * sc.cfg.area_m
    fading = rayleigh_fading((n, k), g)
    out = {"channel eval": timed(lambda: uplink_rates(uav, sc.users[0], sc.cfg.altitude_m, ch, fading), 20)}
    gcfg = GraphConfig(name="ra_qagc", m=m, n_cand=max(2 * m, n + 1), n0=max(1000, 4 * m), **STAGE1)
    t = time.perf_counter()
    graph, _ = condense(sc, ch, gcfg)
    out["stage 1"] = time.perf_counter() - t
    task = Task(sc, ch, graph)
    env = task.env(64, seed=0)
    wp, slot = env._waypoint.clone(), torch.ones(64, dtype=torch.long)
    out["env step (B=64)"] = timed(lambda: env.slot_metrics(wp, slot), 20)
    iql_cls = LEARNERS["iql"]

    def iql_batch():
        learner = iql_cls(iql_cls.config_class(), task.env_info(), 0)
        train(learner, task.env(20, seed=0), TrainConfig(episodes=20, num_envs=20, progress=False), log=lambda *a: None)

    out["IQL episode batch"] = timed(iql_batch, 1)
    return out


def cost_table() -> None:
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; stage 1 = RA-QAGC with {STAGE1['chains']} chains x {STAGE1['i_max']} iterations")
    for axis, sizes in SIZES.items():
        rows = [(s, costs(**{k.lower(): v for k, v in {**BASE, axis: s}.items()})) for s in sizes]
        names = list(rows[0][1])
        print(f"\n{axis:>5} | " + " | ".join(f"{c:>18}" for c in names) + "   [seconds]")
        for s, c in rows:
            print(f"{s:>5} | " + " | ".join(f"{c[name]:>18.3e}" for name in names))
        x = np.log([s for s, _ in rows])
        slopes = [np.polyfit(x, np.log([c[name] for _, c in rows]), 1)[0] for name in names]
        print(f"{'exp.':>5} | " + " | ".join(f"{e:>18.2f}" for e in slopes) + f"   (time ~ {axis}^exponent)")


def densification_table(k: int = 1000, fleet=(3, 5, 10, 20), layout: str = "hotspots") -> None:
    print(f"\nK = {k} users ({layout}) on 1 km^2, UAVs at the K-means centroids of the users; time-averaged over 32 Rayleigh draws")
    print(f"{'N':>3} | {'inter_cell total':>16} | {'outage':>7} | {'co_channel total':>16} | {'outage':>7}   [Mbps]")
    ev = EvalConfig()
    for n in fleet:
        sc = make_scenario(ScenarioConfig(num_users=k, num_uavs=n, seed=0, layout=layout))
        base = ChannelConfig()
        graph, _ = condense(sc, base, GraphConfig(name="kmeans_static", cache_dir=None, compute_optimum=False))
        xy = graph.waypoints[graph.deployment]
        cells = []
        for interference in ("inter_cell", "co_channel"):
            m = evaluate_deployment(xy, sc, replace(base, interference=interference), ev.fading_draws, seed=0)
            cells += [f"{float(m['total_mbps']):>16.1f}", f"{float(m['outage_fraction']):>7.1%}"]
        print(f"{n:>3} | " + " | ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=["cost", "densification"])
    args = ap.parse_args()
    if args.only in (None, "cost"):
        cost_table()
    if args.only in (None, "densification"):
        densification_table(layout="hotspots")
        densification_table(layout="uniform")


if __name__ == "__main__":
    main()
