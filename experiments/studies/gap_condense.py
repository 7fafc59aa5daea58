"""Gap in J to the exhaustive optimum over scenario seeds: ra_qagc, snr, kmeans_static.

    python experiments/studies/gap_condense.py --seeds 10

Paper scenario (Table 1); the optimum is over all C(200, 3) pre-screened deployments.
Prints one row per seed and the median / worst gap of each scheme.
"""

from __future__ import annotations

import argparse
import statistics

from rl_uav.condensation import GraphConfig
from rl_uav.condensation.condensers import CONDENSERS, CondenseContext
from rl_uav.experiment.stage1 import gap_percent
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario

SCHEMES = ["ra_qagc", "kmeans", "snr", "kmeans_static", "random"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--chains", type=int, default=32)
    args = ap.parse_args()
    channel = ChannelConfig()
    gaps = {s: [] for s in SCHEMES}
    print(f"{'seed':>4} {'J_opt':>9} " + " ".join(f"{s:>14}" for s in SCHEMES) + "   (gap % of |J_opt|)")
    for seed in range(args.seeds):
        scenario = make_scenario(ScenarioConfig(seed=seed))
        row = []
        j_opt = None
        for name in SCHEMES:
            ctx = CondenseContext(scenario, channel, GraphConfig(name=name, chains=args.chains))
            graph = CONDENSERS[name](ctx)
            if j_opt is None:
                _, j_opt, _ = ctx.optimum()
            j = graph.meta.get("energy")
            if j is None:
                j = ctx.energy_of_positions(graph.waypoints[graph.deployment])
            gaps[name].append(gap_percent(j, j_opt))
            row.append(gaps[name][-1])
        print(f"{seed:>4} {j_opt:>9.2f} " + " ".join(f"{g:>14.2f}" for g in row))
    print(f"{'median':>14} " + " ".join(f"{statistics.median(gaps[s]):>14.2f}" for s in SCHEMES))
    print(f"{'worst':>14} " + " ".join(f"{max(gaps[s]):>14.2f}" for s in SCHEMES))


if __name__ == "__main__":
    main()
