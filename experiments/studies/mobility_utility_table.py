"""Moving users: every learner's utility beside the yardsticks of both graphs, as one table per preset.

    python experiments/studies/mobility_utility_table.py MOB MOB_behaviour MOBSEEDS ... MOBYARD MOBYARDGRID IQLDIRS

Reads the results.json of ``python -m rl_uav.train`` runs on the moving-user presets (any folders;
a folder whose name ends in ``_behaviour`` or ``_b`` holds runs rescored with
``experiments/reproduce/rescore.py ... eval.policy=behaviour``). Per preset and scheme it prints the IQM of
the time-averaged and final total throughput, the total as a fraction of ``static_best``'s on
the RA-QAGC graph, the IQM of the time-averaged utility U (what every learner trains on and every
planner maximises), U as a fraction of ``static_best``'s on the 100 m grid (``graph=grid_coarse``,
the deep learners' graph) and the share of the gap from it to the grid's tracker that U closes.
Then, per learner, the scenarios on which its mean U beats the grid's ``static_best``.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from rl_uav.reporting.stats import iqm

NAMES = {"igcvis": "iGCVis", "vdn": "VDN", "jutap": "JUTAP", "static_best": "static_best",
         "static_best_hold": "static_best held from slot 0", "tracker": "tracker (H = 10)", "oracle": "oracle"}
LEARNERS = ("iGCVis", "VDN", "JUTAP")


def label(results: dict, run_dir: str, behaviour: bool) -> str:
    scheme = results["scheme"]
    if scheme == "ra_qagc":
        name = "RA-QAGC, mean-channel reward (best IQL)" if "reward_channel=mean" in run_dir else "RA-QAGC, the paper's IQL with the slot"
    else:
        name = NAMES.get(scheme, scheme) + (", behaviour policy" if behaviour else "")
    return name + (", grid" if "graph=grid_coarse" in run_dir else "")


def collect(roots: list[Path]) -> dict:
    """(preset, label) -> [(scenario seed, time-avg total, final total, time-avg U)]"""
    runs = defaultdict(list)
    for root in roots:
        behaviour = root.name.endswith(("_behaviour", "_b"))
        for f in sorted(root.rglob("results.json")):
            r, d = json.loads(f.read_text()), f.parent.name
            preset = re.search(r"scenario=(\w+)", d)
            if preset is None:
                continue
            runs[preset.group(1), label(r, d, behaviour)].append(
                (r["scenario_seed"], r["time_avg"]["total_mbps"], r["final"]["total_mbps"], r["time_avg"]["utility"]))
    return runs


def q(values) -> float:
    return float(iqm(np.array(values)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="folders of finished runs")
    runs = collect(ap.parse_args().dirs)
    for preset in sorted({p for p, _ in runs}):
        group = {name: v for (p, name), v in runs.items() if p == preset}
        needed = ["static_best", "static_best, grid", "tracker (H = 10), grid"]
        if any(n not in group for n in needed):
            print(f"\n{preset}: skipped (needs the runs of {', '.join(needed)})")
            continue
        sb_total = q([x[1] for x in group["static_best"]])
        sb_u, tr_u = (q([x[3] for x in group[n]]) for n in needed[1:])
        print(f"\n{preset}\n")
        print("| scheme | runs | total, time-avg [Mbps] | total, final | of static_best (total) | utility U | U / static_best on the grid | gap closed on the grid (U) |")
        print("|---|---|---|---|---|---|---|---|")
        for name, v in sorted(group.items(), key=lambda kv: -q([x[3] for x in kv[1]])):
            total, final, u = q([x[1] for x in v]), q([x[2] for x in v]), q([x[3] for x in v])
            print(f"| {name} | {len(v)} | {total:.1f} | {final:.1f} | {total / sb_total:.2f} | {u:.1f} | {u / sb_u:.2f} | {(u - sb_u) / (tr_u - sb_u):.2f} |")
        reference = {x[0]: x[3] for x in group["static_best, grid"]}
        for name in (n for n in group if n.split(",")[0] in LEARNERS):
            per = defaultdict(list)
            for s, _, _, u in group[name]:
                per[s].append(u)
            wins = sum(np.mean(per[s]) > reference[s] for s in per)
            above = sum(u > reference[s] for s, _, _, u in group[name])
            print(f"- {name}: mean U beats the grid's static_best on {wins} of {len(per)} scenarios ({above} of {len(group[name])} runs)")


if __name__ == "__main__":
    main()
