"""How many scenario seeds and learning seeds a comparison needs: the report's verdict rule, simulated.

    python experiments/studies/power_table.py runs/paper10/main
    python experiments/studies/power_table.py DIR --schemes ra_qagc gc_kmeans --sims 300

From the finished jobs under DIR it measures, on the time-averaged total, the two spreads
that decide a verdict of the report (P(a > b) with its two-level bootstrap interval):

- *run-to-run* (sigma): the sd of learning seeds within a scenario seed, pooled over the
  scenarios and the given schemes;
- *scheme-by-scenario* (tau): how much the gap between two schemes moves from scenario
  to scenario, beyond what the run noise explains. A spread that every scheme shares (a
  scenario where everything is easier) cancels in a per-scenario comparison; this does not.

Then it simulates two schemes whose means differ by 5 % and 10 % of the measured mean,
with those spreads, and prints how often the report's rule says *holds* (the power) for
each number of scenario seeds and learning seeds, beside how often it gives a verdict when
the schemes are equal (the false-verdict rate).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from rl_uav.reporting.power import spreads as measured_spreads
from rl_uav.reporting.power import verdict_rate
from rl_uav.reporting.runs import collect_runs
from rl_uav.reporting.tables import HEADLINE, by_task, grouped


def spreads(root: str, schemes: list[str]) -> tuple[float, float, float]:
    """(mean, sigma, tau) of HEADLINE over the default-setting runs of ``schemes`` under ``root``."""
    groups = grouped(collect_runs(root))
    tasks = {s: by_task(groups[s, ""], HEADLINE) for s in schemes if (s, "") in groups}
    if len(tasks) < 2:
        raise SystemExit(f"error: {root} needs default-setting runs of at least two of {', '.join(schemes)}")
    return measured_spreads(tasks)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("root", help="a comparison folder (e.g. the main part of paper_comparison.py)")
    p.add_argument("--schemes", nargs="+", default=["ra_qagc", "gc_kmeans"],
                   help="the schemes whose spreads are pooled (default: the paper's two learners on condensed graphs, its closest claim)")
    p.add_argument("--scenarios", nargs="+", type=int, default=[5, 10, 20, 40])
    p.add_argument("--runs", nargs="+", type=int, default=[3, 5, 10])
    p.add_argument("--gaps", nargs="+", type=float, default=[0.05, 0.10], help="differences, as fractions of the mean")
    p.add_argument("--sims", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    mean, sigma, tau = spreads(args.root, args.schemes)
    print(f"measured on {args.root} ({', '.join(args.schemes)}; {HEADLINE}): mean {mean:.1f} Mbps, "
          f"run-to-run sd {sigma:.2f} Mbps, scheme-by-scenario sd {tau:.2f} Mbps\n")
    rng = np.random.default_rng(args.seed)
    head = ["scenario seeds", "learning seeds"] + [f"power, {g:.0%} gap" for g in args.gaps] + ["false verdicts, equal"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for s, r in itertools.product(args.scenarios, args.runs):
        power = [verdict_rate(s, r, g * mean, sigma, tau, args.sims, rng)[0] for g in args.gaps]
        false = verdict_rate(s, r, 0.0, sigma, tau, args.sims, rng)[1]
        print(f"| {s} | {r} | " + " | ".join(f"{x:.2f}" for x in power) + f" | {false:.3f} |", flush=True)
    print(f"\n({args.sims} simulated comparisons per cell; power = share with the verdict *holds*)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
