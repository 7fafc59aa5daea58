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


# (algo, graph) -> the paper's row name; "GC-x" is IQL on the x graph (paper Section V)
PAPER_SCHEMES = {
    ("iql", "ra_qagc"): "RA-QAGC",
    ("iql", "kmeans"): "GC-km",
    ("iql", "snr"): "GC-SNRP",
    ("static", "kmeans_static"): "K-means",
    ("static", "random"): "Random",
}


def scheme_name(algo: str, graph: str) -> str:
    """The paper's name of a row, or ``extra: <algo> on <graph>`` for rows the paper does not have."""
    return PAPER_SCHEMES.get((algo, graph), f"extra: {algo} on {graph}")


def collect(root: str | Path) -> list[dict]:
    """Every results.json under ``root``."""
    return [json.loads(p.read_text()) | {"_path": str(p.parent)} for p in sorted(Path(root).rglob("results.json"))]


def summary_rows(runs: list[dict]) -> list[dict]:
    """Mean (and count) over seeds of each (algo, graph) pair."""
    groups = defaultdict(list)
    for r in runs:
        groups[(r["algo"], r["graph"])].append(r)
    rows = []
    order = list(PAPER_SCHEMES)
    for (algo, graph), rs in sorted(groups.items(), key=lambda kv: (order.index(kv[0]) if kv[0] in order else len(order), kv[0])):
        row = {"scheme": scheme_name(algo, graph), "algo": algo, "graph": graph, "runs": len(rs)}
        for part in ("time_avg", "final"):
            for k in ("total_mbps", "priority_mbps", "utility", "outage_fraction", "jain"):
                values = [r[part][k] for r in rs]
                row[f"{part}.{k}"] = statistics.fmean(values)
                row[f"{part}.{k}.std"] = statistics.stdev(values) if len(values) > 1 else 0.0
        row["train_seconds"] = statistics.fmean(r["train_seconds"] for r in rs)
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    cols = ["scheme", "algo", "graph", "runs", "time_avg.total_mbps", "time_avg.priority_mbps", "final.total_mbps", "final.priority_mbps",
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
