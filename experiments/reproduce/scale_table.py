"""The comparison at scale as one table: every scheme at N = 10 and N = 20, co_channel and inter_cell.

    python experiments/reproduce/scale_table.py OUT/scale_static OUT/scale_iql ... [--out scale.md]
    python experiments/reproduce/scale_table.py OUT            # every results.json below OUT

Reads the runs of ``experiments/reproduce/paper_comparison.py --parts scale_* scale20_*`` (any folders of
``python -m rl_uav.train`` runs under ``+preset=scale*``), groups them by fleet size N, interference
and scheme (and, for a learner, the episodes it trained: one row per budget), and prints per group the interquartile mean of the time-averaged total throughput
with the report's 95 % interval (two-level bootstrap over scenario seeds, then runs), the final
total, the priority throughput, outage and Jain (IQMs), the fraction of ``static_best``'s total
(flown from the fixed starts, as the learners start) and of its hold from slot 0 (as the static
schemes are placed), and the runs (scenario seeds x learning seeds). Schemes that refuse a size are run through the
CLI (their refusal comes before any training) and listed as "refused (reason)".
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from rl_uav.reporting import stats
from rl_uav.reporting.schemes import named_scheme, scheme_rank
from rl_uav.reporting.tables import metric, paper_name

PRESETS = {(10, "co_channel"): "scale", (10, "inter_cell"): "scale_inter_cell", (20, "co_channel"): "scale20", (20, "inter_cell"): "scale20_inter_cell"}
REFUSED = ["jutap", "optimal"]  # searches exponential in N: the joint DQN's D^N actions, the exhaustive optimum's C(N_cand, N)
METRICS = [("final.total_mbps", "final total"), ("time_avg.priority_mbps", "priority"), ("time_avg.outage_fraction", "outage"),
           ("time_avg.jain", "Jain")]
ORDER = ["ra_qagc", "gc_kmeans", "vdn", "vdn_id", "igcvis", "igcvis_id", "static_ra_qagc", "kmeans", "random", "static_best", "static_best_hold", "tracker"]


def name_of(scheme: str, results: dict) -> str:
    horizon = results.get("planner", {}).get("horizon")
    return paper_name(scheme) + (f" ({horizon} slot{'s' if horizon > 1 else ''} ahead)" if scheme == "tracker" else "")


def load(roots: list[Path]) -> dict:
    # (N, interference, scheme, episodes trained) -> scenario seed -> results: one budget a row
    groups = defaultdict(lambda: defaultdict(list))
    for root in roots:
        for f in sorted(root.rglob("results.json")):
            cfg_file = f.parent / ".hydra" / "config.yaml"
            if not cfg_file.is_file():
                continue
            cfg = yaml.safe_load(cfg_file.read_text())
            r = json.loads(f.read_text())
            n, interference = int(cfg["scenario"]["num_uavs"]), cfg["channel"]["interference"]
            if (n, interference) in PRESETS and cfg["scenario"]["name"].startswith("scale"):
                groups[(n, interference, named_scheme(r), int(r["episodes"]))][r["scenario_seed"]].append(r)
    return groups


def refusal(scheme: str, preset: str) -> str:
    with tempfile.TemporaryDirectory() as run_dir:
        r = subprocess.run([sys.executable, "-m", "rl_uav.train", f"+experiment={scheme}", f"+preset={preset}", "train.episodes=0",
                            f"hydra.run.dir={run_dir}", "hydra.output_subdir=null", "logger.figures=false"],
                           capture_output=True, text=True, timeout=600)
    if r.returncode == 0:
        return ""
    lines = r.stderr.strip().splitlines()
    return lines[-1].removeprefix("error: ") if lines else f"exit {r.returncode}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("roots", nargs="+", type=Path)
    p.add_argument("--out", type=Path)
    p.add_argument("--no-refusals", action="store_true", help="skip running the refused schemes")
    args = p.parse_args(argv)
    groups = load(args.roots)
    blank = " | " * len(METRICS)
    lines = ["| N | interference | scheme | episodes | time-avg total [Mbps], IQM [95 % CI] | of static_best (flown from the starts) | of static_best held | "
             + " | ".join(h for _, h in METRICS) + " | runs |", "|---|---|---|---|---|---|---|" + "---|" * len(METRICS) + "---|"]
    for (n, interference), preset in PRESETS.items():
        here = {(s, e): g for (gn, gi, s, e), g in groups.items() if (gn, gi) == (n, interference)}
        if not here:
            continue
        def iqm_of(scheme):  # the yardsticks train nothing: one row each
            runs = here.get((scheme, 0))
            return float(stats.iqm(np.array([metric(r, "time_avg.total_mbps") for rs in runs.values() for r in rs]))) if runs else np.nan

        best_iqm, held_iqm = iqm_of("static_best"), iqm_of("static_best_hold")
        for scheme, episodes in sorted(here, key=lambda k: (scheme_rank(k[0], ORDER), k[0], -k[1])):
            runs = here[(scheme, episodes)]
            strata = [np.array([metric(r, "time_avg.total_mbps") for r in rs]) for _, rs in sorted(runs.items())]
            point, low, high = stats.iqm_interval(strata)
            ci = f"{point:.1f} [{low:.1f}, {high:.1f}]" if np.isfinite(low) else f"{point:.1f}"
            pooled = [r for rs in runs.values() for r in rs]
            others = " | ".join(f"{float(stats.iqm(np.array([metric(r, m) for r in pooled]))):.3g}" for m, _ in METRICS)
            lines.append(f"| {n} | {interference} | {name_of(scheme, pooled[0])} | {episodes or '-'} | {ci} | {point / best_iqm:.2f} | {point / held_iqm:.2f} | "
                         f"{others} | {len(pooled)} ({len(runs)} scenarios) |")
        for scheme in ORDER:  # a scheme with no runs at this size says so (its cost: experiments/bench/bench_fleet.py)
            if not any(s == scheme for s, _ in here):
                lines.append(f"| {n} | {interference} | {paper_name(scheme)} | | not run | | | {blank} |")
        if not args.no_refusals:
            for scheme in REFUSED:
                why = refusal(scheme, preset)
                if why:
                    lines.append(f"| {n} | {interference} | {paper_name(scheme)} | | refused ({why}) | | | {blank} |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
