"""``python -m rl_uav.report DIR``: a table of every results.json under DIR (mean over seeds).

A first version: the paper comparison (IQM, bootstrap intervals, figures 1-6) builds on it.
"""

from __future__ import annotations

import sys

from rl_uav.reporting.tables import PAPER_MBPS, collect, markdown, summary_rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m rl_uav.report DIR", file=sys.stderr)
        return 2
    runs = collect(argv[0])
    if not runs:
        print(f"error: no results.json under {argv[0]}", file=sys.stderr)
        return 2
    print(markdown(summary_rows(runs)))
    print("\nPaper (reported, Section V): " + ", ".join(f"{k} {t}/{p}" for k, (t, p) in PAPER_MBPS.items()) + "  [total/priority Mbps]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
