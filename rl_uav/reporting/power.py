"""What a comparison's design can detect: the power of the report's verdict rule.

A verdict (``tables.verdict``) says *holds* when the two-level interval of P(a > b) lies
above 0.5. Whether a true gap gets that verdict depends on two spreads, both measured on
the runs at hand:

- *run-to-run* (sigma): the sd of learning seeds within a scenario seed;
- *scheme-by-scenario* (tau): how much the gap between two schemes moves from scenario
  to scenario beyond what the run noise explains (a spread every scheme shares, a
  scenario where everything is easier, cancels in a per-scenario comparison; this does not).

``detectable_gap`` turns them into the smallest gap the design (S scenario seeds, n runs
each) finds with 80 % power: a normal approximation on the per-scenario gaps,
c (z_a + z_power) sd(gap) / sqrt(S), with z_a the expanded tail the interval uses
(``stats.tail``) and c = ``RANK_RULE_FACTOR``: the rule reads P(a > b), a rank statistic
bounded by 1 on each scenario, and needs about 1.35 times the gap a t test on the gaps
would (simulated at 10 x 3 and 5 x 2 designs, tau / sigma from 0.2 to 3: power 0.7-0.9 at
the gap given). ``verdict_rate`` simulates the rule itself (``experiments/studies/power_table.py``
prints it for designs of any size, and a test checks the two agree). So a *split* or
*unclear* verdict beside a detectable gap of 8 % says "no verdict at this design", not
"no effect": an effect smaller than that is missed more often than not.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.stats import norm

from rl_uav.reporting.stats import probability_of_improvement, tail

POWER = 0.8
RANK_RULE_FACTOR = 1.35


def gap_for(sd_gap: float, scenarios: int, power: float = POWER, level: float = 0.95) -> float:
    """The gap detected with probability ``power`` by ``scenarios`` scenario seeds whose
    per-scenario gaps (of run means) have sd ``sd_gap``."""
    z = norm.ppf(1 - tail(level, scenarios)) + norm.ppf(power)
    return float(RANK_RULE_FACTOR * z * sd_gap / np.sqrt(scenarios))


def detectable_gap(x_tasks: dict, y_tasks: dict, power: float = POWER, level: float = 0.95) -> tuple[float, float]:
    """(gap, gap as a fraction of the pooled mean): the smallest difference of means the
    design of ``x_tasks`` / ``y_tasks`` (task -> runs) detects with probability ``power``,
    from the sd of the per-scenario gaps over the shared tasks; NaN with fewer than 3 shared
    tasks (no spread across scenarios can be measured)."""
    tasks = sorted(set(x_tasks) & set(y_tasks))
    if len(tasks) < 3:
        return math.nan, math.nan
    gaps = np.array([np.mean(x_tasks[t]) - np.mean(y_tasks[t]) for t in tasks])
    gap = gap_for(float(gaps.std(ddof=1)), len(tasks), power, level)
    mean = float(np.mean([v for t in tasks for v in (*x_tasks[t], *y_tasks[t])]))
    return gap, (gap / abs(mean) if mean else math.nan)


def spreads(tasks: dict[str, dict]) -> tuple[float, float, float]:
    """(mean, sigma, tau) of the runs ``tasks`` (scheme -> task -> runs) of two or more schemes."""
    within, means = [], {}
    for s, by_seed in tasks.items():
        within += [np.var(v, ddof=1) for v in by_seed.values() if len(v) > 1]
        means[s] = {t: np.mean(v) for t, v in by_seed.items()}
    sigma = float(np.sqrt(np.mean(within))) if within else 0.0
    runs = np.mean([len(v) for by_seed in tasks.values() for v in by_seed.values()])
    tau2 = []
    for a, b in itertools.combinations(means, 2):
        shared = sorted(set(means[a]) & set(means[b]))
        if len(shared) > 2:
            gap = np.array([means[a][t] - means[b][t] for t in shared])
            tau2.append((np.var(gap, ddof=1) - 2 * sigma**2 / runs) / 2)
    mean = float(np.mean([v for by_seed in tasks.values() for vs in by_seed.values() for v in vs]))
    return mean, sigma, float(np.sqrt(max(0.0, np.median(tau2)))) if tau2 else 0.0


def verdict_rate(scenarios: int, runs: int, gap: float, sigma: float, tau: float, sims: int, rng: np.random.Generator,
                 reps: int = 1000) -> tuple[float, float]:
    """(share of 'holds', share of any verdict) for scheme a ahead of b by ``gap``, with
    run-to-run sd ``sigma`` and a per-scheme, per-scenario effect of sd ``tau``: ``sims``
    simulated comparisons, one bootstrap of ``reps`` replicates each."""
    holds = verdicts = 0
    for k in range(sims):  # one bootstrap per simulated comparison (each is vectorised)
        effect = rng.normal(0.0, tau, size=(2, scenarios))
        a = {t: gap + effect[0, t] + rng.normal(0.0, sigma, runs) for t in range(scenarios)}
        b = {t: effect[1, t] + rng.normal(0.0, sigma, runs) for t in range(scenarios)}
        _, low, high, _ = probability_of_improvement(a, b, reps=reps, seed=k)
        holds += low > 0.5
        verdicts += low > 0.5 or high < 0.5
    return holds / sims, verdicts / sims
