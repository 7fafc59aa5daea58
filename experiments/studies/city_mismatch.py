"""What each planner loses when it plans with the textbook model in a city it does not know.

    python experiments/studies/city_mismatch.py                  # settings city, city_mobile; scenario seeds 0-2
    python experiments/studies/city_mismatch.py --table-only     # the table again from the committed records
    python experiments/studies/city_mismatch.py --settings city --seeds 0 --out /tmp/mm

Settings: ``city`` = the paper scenario (Table 1) over an urban city (``channel.los_model=city``);
``city_mobile`` = the migration preset over the same kind of city. Graph: ``kmeans`` (channel-blind,
so the graph is the same whatever the planners know). Each planner (static_best, the clairvoyant
tracker with H = 10, the oracle) plans twice: with the statistical sigmoid (``textbook``, what a
practitioner without a city map has) and with the city (``city``, an upper reference); both are
scored by the same faded greedy rollouts on the city. Records: one row per (setting, seed,
planner, model) with the time-averaged utility, total and priority throughput; table.md is made
from them alone.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from rl_uav.condensation import GraphConfig
from rl_uav.experiment.configs import EvalConfig
from rl_uav.experiment.evaluation import policy_evaluation
from rl_uav.experiment.stage1 import graph_for
from rl_uav.experiment.training import Task
from rl_uav.physics import ChannelConfig, ScenarioConfig, make_scenario
from rl_uav.reporting.docs import put_between_markers
from rl_uav.reporting.cities import mismatch_table
from rl_uav.planners import Oracle, OracleConfig, StaticBest, StaticBestConfig, Tracker, TrackerConfig, without_hop_limit

MARKER = "city_mismatch"  # the table's place in docs/findings/cities.md
HERE = Path(__file__).resolve().parents[1] / "results" / "city_mismatch"
SETTINGS = {
    "city": ScenarioConfig(),
    "city_mobile": ScenarioConfig(name="migration", mobility="migration", venue_distance_m=500.0, user_speed_mps=1.4,
                                  slot_s=30.0, v_max_mps=5.0),
}
PLANNERS = {
    "static_best": (StaticBest, lambda m: StaticBestConfig(channel_model=m)),
    "tracker": (Tracker, lambda m: TrackerConfig(horizon=10, channel_model=m)),
    "oracle": (Oracle, lambda m: OracleConfig(channel_model=m)),
}
MODELS = ("textbook", "city")


def measure(setting: str, seed: int, ev: EvalConfig, planners=tuple(PLANNERS), done=frozenset(), log=print) -> list[dict]:
    """Rows of ``planners`` on one scenario seed; (planner, model) pairs in ``done`` are skipped."""
    scenario = make_scenario(replace(SETTINGS[setting], seed=seed).validate())
    channel = ChannelConfig(los_model="city").validate()
    graph = graph_for(scenario, channel, GraphConfig(name="kmeans").validate(scenario.cfg.num_uavs), log=lambda *_: None)
    rows = []
    for name in planners:
        cls, make_cfg = PLANNERS[name]
        task = Task(scenario, channel, graph if cls.hop_limited else without_hop_limit(graph))
        for model in MODELS:
            if (name, model) in done:
                continue
            t0 = time.perf_counter()
            planner = cls(make_cfg(model).validate(), task, 0)
            scored = policy_evaluation(task, planner, ev, 0)["time_avg"]
            rows.append({"setting": setting, "scenario_seed": seed, "planner": name, "channel_model": model,
                         "utility": scored["utility"], "total_mbps": scored["total_mbps"], "priority_mbps": scored["priority_mbps"],
                         "seconds": time.perf_counter() - t0})
            log(f"{setting} seed {seed} {name} {model}: utility {scored['utility']:.2f} ({rows[-1]['seconds']:.0f} s)")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--settings", default="city,city_mobile")
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--fading-draws", type=int, default=8)
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--out", type=Path, default=HERE)
    p.add_argument("--docs", type=Path, default=None, help="also put the table into this page, between its markers")
    p.add_argument("--planners", default=",".join(PLANNERS))
    p.add_argument("--append", action="store_true", help="keep the rows already in --out's records and add the missing ones")
    p.add_argument("--table-only", action="store_true")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "records.json"
    if args.table_only:
        if not path.is_file():
            print(f"--table-only: no records at {path}", file=sys.stderr)
            return 2
        records = json.loads(path.read_text())
    else:
        settings = [s for s in args.settings.split(",") if s]
        bad = [s for s in settings if s not in SETTINGS]
        if bad:
            print(f"--settings must be from {', '.join(SETTINGS)}, got {bad[0]!r}", file=sys.stderr)
            return 2
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s]
        except ValueError:
            print(f"--seeds must be whole numbers separated by commas, got {args.seeds!r}", file=sys.stderr)
            return 2
        planners = [s for s in args.planners.split(",") if s]
        bad = [s for s in planners if s not in PLANNERS]
        if bad:
            print(f"--planners must be from {', '.join(PLANNERS)}, got {bad[0]!r}", file=sys.stderr)
            return 2
        ev = EvalConfig(fading_draws=args.fading_draws, starts=args.starts).validate()
        eval_record = {"fading_draws": ev.fading_draws, "starts": ev.starts}
        rows = []
        if args.append and path.is_file():
            old = json.loads(path.read_text())
            if old["eval"] != eval_record:
                print(f"--append: {path} was made with eval {old['eval']}, not {eval_record}", file=sys.stderr)
                return 2
            rows = old["rows"]
        requested = settings
        if rows:
            settings = list(dict.fromkeys(old["settings"] + settings))
        for setting in requested:
            for seed in seeds:
                done = {(r["planner"], r["channel_model"]) for r in rows if r["setting"] == setting and r["scenario_seed"] == seed}
                rows += measure(setting, seed, ev, planners, frozenset(done))
                records = {"settings": settings, "graph": "kmeans", "eval": eval_record, "rows": rows}
                path.write_text(json.dumps(records, indent=1) + "\n")  # kept after every seed: a cut run keeps its rows
    text = mismatch_table(records)
    (args.out / "table.md").write_text(text)
    if args.docs is not None:
        put_between_markers(args.docs, MARKER, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
