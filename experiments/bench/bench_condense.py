"""Wall time of stage 1: RA-QAGC and the exhaustive optimum, and how each grows.

    python experiments/bench/bench_condense.py

Paper numbers: N0=1000, N_cand=200, M=100, N=3, K=100, 32 chains x 3000 steps.
Goals on a 2-core machine: RA-QAGC under 2 s, exhaustive (1,313,400 deployments) under 10 s.
"""

from __future__ import annotations

import math
import time

import torch

from rl_uav.condensation import GraphConfig, condense
from rl_uav.condensation.condensers import CondenseContext
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main():
    channel = ChannelConfig()
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    print(f"{'what':<12} {'N':>3} {'N_cand':>6} {'chains':>6} {'deployments':>12} {'wall [s]':>9} {'dep/s':>10}")
    for n, n_cand, chains in [(3, 200, 32), (3, 200, 1), (3, 200, 128), (3, 100, 32), (3, 400, 32), (5, 200, 32), (10, 200, 32)]:
        scenario = make_scenario(ScenarioConfig(num_uavs=n))
        cfg = GraphConfig(name="ra_qagc", n_cand=n_cand, m=min(100, n_cand), chains=chains, compute_optimum=False, cache_dir=None)
        wall, _ = timed(lambda: condense(scenario, channel, cfg))
        evals = chains * (cfg.i_max + 1)
        print(f"{'ra_qagc':<12} {n:>3} {n_cand:>6} {chains:>6} {evals:>12} {wall:>9.2f} {evals / wall:>10.3g}")
    for n, n_cand in [(2, 200), (3, 100), (3, 150), (3, 200), (4, 60), (4, 100)]:
        scenario = make_scenario(ScenarioConfig(num_uavs=n))
        ctx = CondenseContext(scenario, channel, GraphConfig(n_cand=n_cand, m=min(100, n_cand)))
        ctx.screened_energy  # table and pre-screen outside the timed region
        wall, (_, _, count) = timed(ctx.optimum)
        assert count == math.comb(n_cand, n)
        print(f"{'exhaustive':<12} {n:>3} {n_cand:>6} {'-':>6} {count:>12} {wall:>9.2f} {count / wall:>10.3g}")


if __name__ == "__main__":
    main()
