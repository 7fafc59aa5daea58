"""Tables made from saved ``results.json`` files (never from live objects)."""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from pathlib import Path

# the paper's reported numbers (Section V), shown beside ours, never tuned to
PAPER_MBPS = {
    "RA-QAGC": (59.4, 23.9),
    "GC-km": (51.7, 17.9),
    "K-means": (45.2, 15.4),
    "GC-SNRP": (37.8, 12.6),
    "iGCVis (GVis&Comm)": (36.7, 11.6),
    "Random": (33.9, 9.7),
    "JUTAP": (28.2, 8.4),
}


def collect(root: str | Path) -> list[dict]:
    """Every results.json under ``root``."""
    return [json.loads(p.read_text()) | {"_path": str(p.parent)} for p in sorted(Path(root).rglob("results.json"))]


def summary_rows(runs: list[dict]) -> list[dict]:
    """Mean (and count) over seeds of each (algo, graph) pair."""
    groups = defaultdict(list)
    for r in runs:
        groups[(r["algo"], r["graph"])].append(r)
    rows = []
    for (algo, graph), rs in sorted(groups.items()):
        row = {"algo": algo, "graph": graph, "runs": len(rs)}
        for part in ("time_avg", "final"):
            for k in ("total_mbps", "priority_mbps", "utility", "outage_fraction", "jain"):
                values = [r[part][k] for r in rs]
                row[f"{part}.{k}"] = statistics.fmean(values)
                row[f"{part}.{k}.std"] = statistics.stdev(values) if len(values) > 1 else 0.0
        row["train_seconds"] = statistics.fmean(r["train_seconds"] for r in rs)
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    cols = ["algo", "graph", "runs", "time_avg.total_mbps", "time_avg.priority_mbps", "final.total_mbps", "final.priority_mbps",
            "final.utility", "final.outage_fraction", "final.jain", "train_seconds"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def cell(r, c):
        if not isinstance(r[c], float):
            return str(r[c])
        spread = r.get(f"{c}.std", 0.0)
        return f"{r[c]:.2f} ± {spread:.2f}" if r["runs"] > 1 and c.endswith("_mbps") else f"{r[c]:.2f}"

    for r in rows:
        lines.append("| " + " | ".join(cell(r, c) for c in cols) + " |")
    return "\n".join(lines) + "\n(mean ± sample standard deviation over runs)"
