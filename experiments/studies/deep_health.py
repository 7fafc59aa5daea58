"""Did any deep run collapse? Each run's training throughput against its first batch's.

    python experiments/studies/deep_health.py DIR [DIR ...]

For every job under the dirs (a folder with ``results.json`` and ``tb/``), reads the
TensorBoard scalar ``train/total_mbps`` (the mean total throughput of each training
batch, exploration included). Its first batch is a random policy's (epsilon = 1 for the
value learners; the actor's 0.01-gain output for ``gnn_ac`` is within 1 % of uniform), so a
run **collapses** when its best batch never exceeds the first by 20 %. Prints per scheme:
runs, collapsed runs, the smallest best/first ratio, and the IQM of the greedy
evaluation's time-averaged total.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from rl_uav.reporting import stats


def training_curve(job: Path) -> list[float]:
    values = {}
    for events in sorted((job / "tb").glob("events.*")):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        if "train/total_mbps" in acc.Tags()["scalars"]:
            values.update({e.step: e.value for e in acc.Scalars("train/total_mbps")})
    return [values[k] for k in sorted(values)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dirs", nargs="+", type=Path)
    args = p.parse_args(argv)
    rows = defaultdict(list)
    for d in args.dirs:
        for res in sorted(d.rglob("results.json")):
            r = json.loads(res.read_text())
            curve = training_curve(res.parent)
            if r.get("algo") in ("gnn_ac", "dqn", "vdn") and curve:
                rows[r["scheme"]].append((max(curve) / curve[0], r["time_avg"]["total_mbps"]))
    print("| scheme | runs | collapsed (best batch < 1.2 x the first) | smallest best / first | IQM time-avg total [Mbps] |")
    print("|---|---|---|---|---|")
    for scheme, runs in sorted(rows.items()):
        ratios = [x for x, _ in runs]
        iqm = float(stats.iqm(np.array([t for _, t in runs])))
        print(f"| {scheme} | {len(runs)} | {sum(x < 1.2 for x in ratios)} | {min(ratios):.2f} | {iqm:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
