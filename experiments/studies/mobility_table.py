"""How much movement can gain: the yardsticks on mobility settings, side by side.

    python experiments/studies/mobility_table.py                        # the yardsticks' table
    python experiments/studies/mobility_table.py --seeds 0 1 2 --horizons 1 10 50 --graph ra_qagc
    python experiments/studies/mobility_table.py --only migration_500

For every setting and scenario seed: ``static_best`` (flown to from the fixed starts),
the ``tracker`` at each horizon, and the ``oracle``, scored exactly as ``python -m
rl_uav.train +experiment=<yardstick>`` scores them (same graph, fixed starts, greedy
rollouts); by default on the mean channel (``--fading rayleigh`` for faded draws).
Prints time-averaged total throughput [Mbps] and each planner's time-averaged utility
as a multiple of static_best's, then the medians over the seeds.
"""

from __future__ import annotations

import argparse
import statistics
import time

from rl_uav.condensation import GraphConfig
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.stage1 import graph_for
from rl_uav.experiment.training import Task
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario
from rl_uav.planners import PLANNERS, OracleConfig, SlotUtility, StaticBestConfig, TrackerConfig, without_hop_limit

# setting -> ScenarioConfig overrides of the paper scenario (the presets in conf/scenario/ and candidates)
# (named as the presets are, so their stage-1 graphs are the presets' cached ones)
SETTINGS = {
    "paper_mobile (hotspot_cycle 150 m)": {"name": "paper_mobile", "mobility": "hotspot_cycle"},
    "hotspot_cycle 300 m": {"mobility": "hotspot_cycle", "cycle_radius_m": 300.0},
    "walk (random_waypoint 1.5 m/s)": {"name": "walk", "mobility": "random_waypoint", "user_speed_mps": 1.5},
    "vehicle (random_waypoint 10 m/s)": {"name": "vehicle", "mobility": "random_waypoint", "user_speed_mps": 10.0},
    **{
        f"migration_{d}": {"name": "migration", "mobility": "migration", "venue_distance_m": float(d), "user_speed_mps": 1.4, "slot_s": 30.0,
                           "v_max_mps": 5.0}
        for d in (300, 500, 700)
    },
}


def yardsticks(overrides: dict, scenario_seed: int, horizons, graph: str, fading: str, draws: int) -> dict[str, tuple[float, float]]:
    """name -> (time-averaged total Mbps, time-averaged utility) of every yardstick."""
    sc = make_scenario(ScenarioConfig(**overrides, seed=scenario_seed))
    ch = ChannelConfig(fading=fading)
    # stage 1 on the default channel config: J is on the mean channel either way, and so the
    # graph is the one (cached) that `python -m rl_uav.train` uses on this scenario
    g = graph_for(sc, ChannelConfig(), GraphConfig(name=graph), log=lambda *_: None)
    ev = EvalConfig(fading_draws=draws)
    planners = {"static_best": ("static_best", StaticBestConfig(), g), "oracle": ("oracle", OracleConfig(), without_hop_limit(g))}
    for h in horizons:
        planners[f"tracker H={h}"] = ("tracker", TrackerConfig(horizon=h), g)
    utility = SlotUtility(g, sc, ch)  # one model for all, so the trackers reuse static_best's search
    out = {}
    for name, (kind, cfg, graph_used) in planners.items():
        task = Task(sc, ch, graph_used)
        res = policy_evaluation(task, PLANNERS[kind](cfg, task, 0, utility), ev, 0)["time_avg"]
        out[name] = (res["total_mbps"], res["utility"])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="scenario seeds")
    p.add_argument("--horizons", type=int, nargs="+", default=[1, 10, 50], help="tracker horizons")
    p.add_argument("--graph", default="ra_qagc")
    p.add_argument("--fading", default="none", choices=["none", "rayleigh"])
    p.add_argument("--draws", type=int, default=8, help="fading draws (with --fading rayleigh)")
    p.add_argument("--only", nargs="*", default=None, help="settings whose name starts with one of these")
    args = p.parse_args(argv)
    chosen = {k: v for k, v in SETTINGS.items() if not args.only or any(k.startswith(o) for o in args.only)}
    print(f"graph={args.graph}, fading={args.fading}; time-averaged total Mbps (utility / static_best's utility)")
    for setting, overrides in chosen.items():
        t0 = time.perf_counter()
        rows = {s: yardsticks(overrides, s, args.horizons, args.graph, args.fading, args.draws) for s in args.seeds}
        names = list(next(iter(rows.values())))
        cells = []
        for name in names:
            per_seed = [f"{rows[s][name][0]:.1f} ({rows[s][name][1] / rows[s]['static_best'][1]:.3f})" for s in args.seeds]
            med = statistics.median(rows[s][name][1] / rows[s]["static_best"][1] for s in args.seeds)
            cells.append(f"  {name:>14}: {' / '.join(per_seed)}   median ratio {med:.3f}")
        print(f"{setting} [seeds {', '.join(map(str, args.seeds))}; {time.perf_counter() - t0:.0f} s]")
        print("\n".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
