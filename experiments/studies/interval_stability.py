"""How far the interval bounds move with the bootstrap seed: a fixed bootstrap against the report's rule.

    python experiments/studies/interval_stability.py                                   # a fixed K-means-like data set
    python experiments/studies/interval_stability.py --records DIR/runs.jsonl.gz --scheme kmeans

For 20 bootstrap seeds it computes the IQM interval of the time-averaged total (one row's
runs by scenario seed) with a fixed number of replicates (2,000, the report's old count)
and with the report's rule (replicates added until each bound's Monte Carlo standard error
is a quarter of 0.1 Mbps), and prints the range of each bound over the seeds and the
replicates used.
"""

from __future__ import annotations

import argparse

import numpy as np

from rl_uav.reporting.stats import interval_with_replicates
from rl_uav.reporting.tables import FIRST_REPS, HEADLINE, MBPS_TOLERANCE, by_task, grouped


def kmeans_like(seed: int = 48, scenarios: int = 10, runs: int = 3) -> list[np.ndarray]:
    """10 scenario seeds x 3 runs: scenarios apart by about 10 Mbps, runs within one by about 4."""
    rng = np.random.default_rng(seed)
    return [m + rng.normal(0.0, 4.0, size=runs) for m in rng.normal(45.0, 10.0, size=scenarios)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--records", help="a report's runs.jsonl.gz (default: a fixed synthetic data set)")
    p.add_argument("--scheme", default="kmeans")
    p.add_argument("--seeds", type=int, default=20)
    args = p.parse_args(argv)
    if args.records:
        from rl_uav.reporting.runs import collect_runs

        groups = grouped(collect_runs(args.records))
        if (args.scheme, "") not in groups:
            raise SystemExit(f"error: --scheme: no default-setting runs of {args.scheme} in {args.records}")
        strata = list(by_task(groups[args.scheme, ""], HEADLINE).values())
    else:
        strata = kmeans_like()
    print(f"{sum(len(s) for s in strata)} runs over {len(strata)} scenario seeds; {args.seeds} bootstrap seeds\n")
    print("| bootstrap | lower bound: min - max | upper bound: min - max | replicates |\n|---|---|---|---|")
    for name, kw in (("fixed 2,000", {"reps": 2000}), ("report's rule", {"reps": FIRST_REPS, "tolerance": MBPS_TOLERANCE})):
        out = np.array([interval_with_replicates(strata, seed=s, **kw) for s in range(args.seeds)])
        low, high, reps = out[:, 1], out[:, 2], out[:, 3]
        print(f"| {name} | {low.min():.2f} - {low.max():.2f} (range {np.ptp(low):.3f}) | "
              f"{high.min():.2f} - {high.max():.2f} (range {np.ptp(high):.3f}) | {int(reps.min()):,} - {int(reps.max()):,} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
