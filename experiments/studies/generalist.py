"""One policy for any user layout against one policy per layout, on layouts the first never saw.

    python experiments/studies/generalist.py GENERALIST_DIR PER_LAYOUT_DIR [PER_LAYOUT_DIR ...]
        [--scheme igcvis] [--metric time_avg.total_mbps] [--yardsticks DIR [DIR ...]]

``GENERALIST_DIR`` holds runs of ``+experiment=igcvis_generalist`` (a fresh layout every
training episode) with ``eval.scenario_seeds=[...]``: each results.json scores the one
trained policy on those scenario seeds' users ("zero_shot"). ``PER_LAYOUT_DIR`` holds runs
of ``--scheme`` trained on each of those scenario seeds (one or several folders). Prints, per scenario seed and over
all, the interquartile mean (whole-run trim) of ``--metric`` (``time_avg.total_mbps``, the
headline; ``time_avg.utility``, the tier-weighted utility every learner trains on;
``time_avg.priority_mbps``; or the same under ``final.``) of each, and the generalist's
fraction of the per-layout figure.

``--yardsticks`` adds a column per planner found in those folders (runs of ``tracker``,
``static_best``, ... on the same scenario seeds, named by their scheme and ``algo.*``
overrides, e.g. ``tracker algo.horizon=1 algo.init=hover``: a one-step planner that knows
the channel and starts from where the UAVs are), and the generalist's fraction of each.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from rl_uav.reporting import stats

METRICS = [f"{when}.{m}" for when in ("time_avg", "final") for m in ("total_mbps", "utility", "priority_mbps")]


def iqm(x) -> float:
    return float(stats.iqm(np.asarray(x, dtype=float))) if len(x) else float("nan")


def value(scored: dict, metric: str) -> float:
    when, name = metric.split(".")
    return scored[when][name]


def planner_name(run_dir: Path, scheme: str) -> str:
    """The scheme and its ``algo.*`` overrides (from ``.hydra/overrides.yaml``), e.g. ``tracker algo.horizon=1``."""
    overrides = run_dir / ".hydra" / "overrides.yaml"
    given = (yaml.safe_load(overrides.read_text()) or []) if overrides.exists() else []
    return " ".join([scheme, *sorted(o for o in given if o.startswith("algo."))])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("generalist", type=Path)
    p.add_argument("per_layout", type=Path, nargs="+")
    p.add_argument("--scheme", default="igcvis")
    p.add_argument("--metric", default="time_avg.total_mbps", choices=METRICS)
    p.add_argument("--yardsticks", type=Path, nargs="+", default=[], help="folders of planner runs on the same scenario seeds")
    args = p.parse_args(argv)
    general, own = defaultdict(list), defaultdict(list)
    for f in sorted(args.generalist.rglob("results.json")):
        for seed, scored in json.loads(f.read_text()).get("zero_shot", {}).items():
            general[int(seed)].append(value(scored, args.metric))
    if not general:
        raise SystemExit(f"error: {args.generalist}: no results.json with zero_shot scores")
    for f in sorted(f for d in args.per_layout for f in d.rglob("results.json")):
        r = json.loads(f.read_text())
        if r.get("scheme") == args.scheme and r["scenario_seed"] in general:
            own[r["scenario_seed"]].append(value(r, args.metric))
    planners: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for f in sorted(f for d in args.yardsticks for f in d.rglob("results.json")):
        r = json.loads(f.read_text())
        if r["scenario_seed"] in general:
            planners[planner_name(f.parent, r["scheme"])][r["scenario_seed"]].append(value(r, args.metric))
    names = sorted(planners)
    print(f"{args.metric}, IQM over runs")
    head = [f"per-layout {args.scheme} (runs)", "generalist, zero-shot (runs)", "generalist / per-layout"]
    head += [h for n in names for h in (n, f"generalist / {n}")]
    print("| scenario seed | " + " | ".join(head) + " |")
    print("|---" * (len(head) + 1) + "|")

    def row(label: str, seeds: list[int]) -> str:
        a = [x for s in seeds for x in own[s]]
        b = [x for s in seeds for x in general[s]]
        ia, ib = iqm(a), iqm(b)
        cells = [f"{ia:.1f} ({len(a)})", f"{ib:.1f} ({len(b)})", f"{ib / ia:.2f}"]
        for n in names:
            y = iqm([x for s in seeds for x in planners[n][s]])
            cells += [f"{y:.1f}", f"{ib / y:.2f}"]
        return f"| {label} | " + " | ".join(cells) + " |"

    for s in sorted(general):
        print(row(str(s), [s]))
    both = [s for s in sorted(general) if own[s]]  # the scenario seeds with runs of each
    print(row(f"all {len(both)} with both", both))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
