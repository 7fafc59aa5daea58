"""Did any deep run collapse? Each run's training throughput against its first batch's.

    python experiments/studies/deep_health.py DIR_OR_ARCHIVE [...]

For every deep job under the dirs (a folder with ``results.json`` and ``tb/``), or in a
report's archive (``runs.jsonl.gz``, each record with its curve), reads the TensorBoard
scalar ``train/total_mbps`` (the mean total throughput of each training batch, exploration
included) and prints per scheme: runs, collapsed runs (``rl_uav.reporting.health``: the best
batch never 20 % above the first, a random policy's) and the smallest best/first ratio.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from rl_uav.reporting.health import DEEP_ALGOS, archive_runs, health_rows, health_table


def training_curve(job: Path) -> list[float]:
    values = {}
    for events in sorted((job / "tb").glob("events.*")):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        if "train/total_mbps" in acc.Tags()["scalars"]:
            values.update({e.step: e.value for e in acc.Scalars("train/total_mbps")})
    return [values[k] for k in sorted(values)]


def folder_runs(root: Path) -> list[tuple[dict, list[float]]]:
    out = []
    for res in sorted(root.rglob("results.json")):
        r = json.loads(res.read_text())
        if r.get("algo") in DEEP_ALGOS:
            out.append((r, training_curve(res.parent)))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("sources", nargs="+", type=Path, help="run folders or runs.jsonl.gz archives")
    args = p.parse_args(argv)
    runs = [run for s in args.sources for run in (archive_runs(s) if s.is_file() else folder_runs(s))]
    print(health_table({"given": health_rows(runs)}), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
