"""Did a deep run collapse? Each run's training throughput against its first batch's.

The training curve (``train/total_mbps``: the mean total throughput of each training batch,
exploration included) starts at a random policy's level: epsilon = 1 for the value learners,
and the actor's 0.01-gain output for ``gnn_ac`` is within 1 % of uniform. A run
**collapses** when its best batch never exceeds the first by :data:`COLLAPSE`. Read from
job folders (``experiments/studies/deep_health.py``) or from a report's committed records
(``runs.jsonl.gz``, whose every record holds its curve), so the docs' table is rebuilt from
the records alone.
"""

from __future__ import annotations

import gzip
import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

COLLAPSE = 1.2  # best batch / first batch below this: the run never learnt
DEEP_ALGOS = ("gnn_ac", "dqn", "vdn")


def archive_runs(path: Path) -> list[tuple[dict, list[float]]]:
    """(results, training curve) of every finished deep run in a report's archive."""
    out = []
    with gzip.open(path, "rt") as f:
        for line in f:
            r = json.loads(line)
            results, curve = r.get("results"), r.get("curve")
            if r.get("status") == "ok" and results and results.get("algo") in DEEP_ALGOS and curve:
                out.append((results, [value for _, value in sorted(curve)]))
    return out


def health_rows(runs: Iterable[tuple[dict, list[float]]]) -> list[dict]:
    """Per scheme (a behaviour-policy rescore is the same training: left out): runs, collapsed
    runs and the smallest best/first ratio (the scores are the reports' own tables: a report
    may hold several settings, whose runs this pools)."""
    by_scheme = defaultdict(list)
    for results, curve in runs:
        if curve and results.get("eval_policy", "greedy") == "greedy":
            by_scheme[results["scheme"]].append(max(curve) / curve[0])
    return [{"scheme": s, "runs": len(v), "collapsed": sum(x < COLLAPSE for x in v), "smallest": min(v)} for s, v in sorted(by_scheme.items())]


def health_table(rows_by_report: dict[str, list[dict]]) -> str:
    lines = [f"| report | scheme | runs | collapsed (best batch < {COLLAPSE} x the first) | smallest best / first |", "|---|---|---|---|---|"]
    for report, rows in rows_by_report.items():
        lines += [f"| {report} | {r['scheme']} | {r['runs']} | {r['collapsed']} | {r['smallest']:.2f} |" for r in rows]
    return "\n".join(lines) + "\n"
