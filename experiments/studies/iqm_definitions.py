"""Does the IQM's definition change a conclusion? Whole runs trimmed against fractional weights.

    python experiments/studies/iqm_definitions.py experiments/results/paper10/main [more dirs]

The report's IQM trims whole runs (``int(n / 4)`` from each end, scipy's ``trim_mean``,
as rliable's implementation computes it). The published definition (Agarwal et al.,
2021) is the mean of the middle 50 % of the empirical distribution: a run that straddles
the 25th or 75th percentile counts with the fraction of it inside. The two agree when n
is a multiple of 4. This prints both for every scheme and setting, and the schemes whose
rank order within a setting differs between them (the conclusions an IQM carries).
"""

from __future__ import annotations

import sys

import numpy as np

from rl_uav.reporting.runs import collect_runs
from rl_uav.reporting.stats import iqm
from rl_uav.reporting.tables import HEADLINE, by_task, grouped, paper_name


def fractional_iqm(x) -> float:
    """The mean of the middle half of the empirical distribution, boundary runs weighted by their share."""
    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    lo, hi = np.arange(n) / n, np.arange(1, n + 1) / n
    weight = np.clip(np.minimum(hi, 0.75) - np.maximum(lo, 0.25), 0, None)
    return float(weight @ x / weight.sum())


def main(argv=None) -> int:
    dirs = sys.argv[1:] if argv is None else argv
    if not dirs:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    by_setting: dict[str, list] = {}
    for (scheme, setting), results in grouped(collect_runs(*dirs)).items():
        values = np.concatenate([np.asarray(v) for v in by_task(results, HEADLINE).values()])
        by_setting.setdefault(setting, []).append((scheme, len(values), float(iqm(values)), fractional_iqm(values)))
    changed = 0
    print(f"| setting | scheme | runs | IQM, whole runs | IQM, fractional | difference |\n|---|---|---|---|---|---|")
    for setting, rows in by_setting.items():
        for scheme, n, whole, frac in rows:
            print(f"| {setting or 'default'} | {paper_name(scheme)} | {n} | {whole:.2f} | {frac:.2f} | {100 * (frac - whole) / whole:+.2f} % |")
        order_whole = [r[0] for r in sorted(rows, key=lambda r: -r[2])]
        order_frac = [r[0] for r in sorted(rows, key=lambda r: -r[3])]
        if order_whole != order_frac:
            changed += 1
            print(f"| {setting or 'default'} | **rank order differs**: {' > '.join(order_whole)} against {' > '.join(order_frac)} | | | | |")
    print(f"\nsettings whose rank order of schemes differs between the definitions: {changed} of {len(by_setting)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
