"""One policy for any user layout against one policy per layout, on layouts the first never saw.

    python experiments/generalist.py GENERALIST_DIR PER_LAYOUT_DIR [PER_LAYOUT_DIR ...] [--scheme igcvis]

``GENERALIST_DIR`` holds runs of ``+experiment=igcvis_generalist`` (a fresh layout every
training episode) with ``eval.scenario_seeds=[...]``: each results.json scores the one
trained policy on those scenario seeds' users ("zero_shot"). ``PER_LAYOUT_DIR`` holds runs
of ``--scheme`` trained on each of those scenario seeds (one or several folders). Prints, per scenario seed and over
all, the interquartile mean (whole-run trim) of the time-averaged total throughput of
each, and the generalist's fraction of the per-layout figure.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from rl_uav.reporting import stats


def iqm(x) -> float:
    return float(stats.iqm(np.asarray(x, dtype=float))) if len(x) else float("nan")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("generalist", type=Path)
    p.add_argument("per_layout", type=Path, nargs="+")
    p.add_argument("--scheme", default="igcvis")
    args = p.parse_args(argv)
    general, own = defaultdict(list), defaultdict(list)
    for f in sorted(args.generalist.rglob("results.json")):
        for seed, scored in json.loads(f.read_text()).get("zero_shot", {}).items():
            general[int(seed)].append(scored["time_avg"]["total_mbps"])
    for f in sorted(f for d in args.per_layout for f in d.rglob("results.json")):
        r = json.loads(f.read_text())
        if r.get("scheme") == args.scheme and r["scenario_seed"] in general:
            own[r["scenario_seed"]].append(r["time_avg"]["total_mbps"])
    if not general:
        raise SystemExit(f"error: {args.generalist}: no results.json with zero_shot scores")
    print(f"| scenario seed | per-layout {args.scheme} (runs) | generalist, zero-shot (runs) | generalist / per-layout |")
    print("|---|---|---|---|")
    for s in sorted(general):
        a, b = iqm(own[s]), iqm(general[s])
        print(f"| {s} | {a:.1f} ({len(own[s])}) | {b:.1f} ({len(general[s])}) | {b / a:.2f} |")
    both = [s for s in general if own[s]]  # the scenario seeds with runs of each
    a = iqm([x for s in both for x in own[s]])
    b = iqm([x for s in both for x in general[s]])
    print(f"| all {len(both)} with both | {a:.1f} ({sum(len(own[s]) for s in both)}) | {b:.1f} ({sum(len(general[s]) for s in both)}) | {b / a:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
