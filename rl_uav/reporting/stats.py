"""Aggregate statistics over runs, with scenarios as the unit of evidence.

Runs are grouped into strata (tasks: one per scenario seed). The point estimate is the
interquartile mean (IQM) of all runs, computed as rliable's implementation does: scipy's
``trim_mean(x, 0.25)``, which drops *whole runs*, ``int(0.25 n)`` from each end (so
n = 3 is the plain mean, n = 15 keeps the middle 9 and n = 30 the middle 16).

Every interval is a percentile interval of a *two-level* bootstrap: each replicate
draws the S scenario seeds with replacement, then the runs within each drawn scenario
with replacement. So an interval speaks for the distribution the scenarios are drawn
from, not for the S draws at hand: a scheme that wins two scenarios and loses the third
gets an interval spanning both outcomes, where resampling runs within fixed scenarios
(rliable's stratified bootstrap) would report certainty. With one scenario the
bootstrap resamples runs only; with one run in all there is no interval (NaN).

The probability of improvement P(X > Y) is the Mann-Whitney statistic on each task
(ties count one half), averaged over the tasks both schemes ran on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.stats import norm, t, trim_mean

REPS = 2000
SEED = 0  # the bootstrap is seeded: one set of runs always gives one report
CUT = 0.25


def iqm(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Interquartile mean of whole runs: ``int(0.25 n)`` runs dropped from each end, the rest
    averaged (scipy's ``trim_mean``, as rliable's implementation computes it)."""
    return trim_mean(np.asarray(x, dtype=float), CUT, axis=axis)


def _nan_iqm(x: np.ndarray) -> np.ndarray:
    """``iqm`` along axis 1 of ``[R, n, ...]`` where NaN marks absent entries (each row may
    hold a different number of runs): sorted, NaN last, ``int(0.25 c)`` cut from each end."""
    x = np.sort(x, axis=1)
    count = np.sum(~np.isnan(x), axis=1, keepdims=True)
    cut = np.floor(CUT * count).astype(int)
    csum = np.concatenate([np.zeros_like(x[:, :1]), np.cumsum(np.nan_to_num(x), axis=1)], axis=1)
    hi = np.take_along_axis(csum, count - cut, axis=1)
    lo = np.take_along_axis(csum, cut, axis=1)
    return ((hi - lo) / (count - 2 * cut))[:, 0]


def two_level_samples(strata: Sequence[np.ndarray], reps: int, rng: np.random.Generator) -> np.ndarray:
    """``[reps, S * n_max, ...]``: each replicate draws S strata with replacement (all of
    them when S = 1), then n_s runs with replacement from each drawn stratum s; NaN pads
    the strata with fewer than n_max runs."""
    strata = [np.asarray(s, dtype=float) for s in strata]
    sizes = np.array([len(s) for s in strata])
    n_max = int(sizes.max())
    padded = np.full((len(strata), n_max, *strata[0].shape[1:]), np.nan)
    for i, s in enumerate(strata):  # a loop over scenario seeds (a handful), not runs
        padded[i, : len(s)] = s
    picked = rng.integers(0, len(strata), size=(reps, len(strata))) if len(strata) > 1 else np.zeros((reps, 1), int)
    n = sizes[picked]  # [R, S]
    runs = np.floor(rng.random((reps, len(strata), n_max)) * n[..., None]).astype(int)
    values = padded[picked[..., None], runs]  # [R, S, n_max, ...]
    values[np.arange(n_max) >= n[..., None]] = np.nan
    return values.reshape(reps, len(strata) * n_max, *values.shape[3:])


def iqm_interval(strata: Sequence[np.ndarray], reps: int = REPS, seed: int = SEED, level: float = 0.95) -> tuple:
    """(IQM, low, high) of the runs in ``strata`` (a list of arrays ``[n_s, ...]``, one per
    scenario seed); the interval is the two-level bootstrap's, NaN with a single run.

    Trailing dimensions (e.g. slots of a curve) are estimated independently, vectorised.
    """
    strata = [np.asarray(s, dtype=float) for s in strata if len(s)]
    if not strata:
        raise ValueError("iqm_interval: no runs")
    pooled = np.concatenate(strata, axis=0)
    point = iqm(pooled, axis=0)
    if len(pooled) == 1:
        nan = np.full_like(point, np.nan)
        return point, nan, nan
    boot = _nan_iqm(two_level_samples(strata, reps, np.random.default_rng(seed)))
    a = tail(level, len(strata))
    low, high = np.quantile(boot, [a, 1 - a], axis=0)
    return point, low, high


def tail(level: float, strata: int) -> float:
    """The tail probability of each end of the interval: Hesterberg's expanded percentile
    interval for ``strata`` >= 2 (the plain ``(1 - level) / 2`` widened as a t interval on
    S - 1 degrees of freedom with the sqrt(S / (S - 1)) bias of the bootstrap variance
    undone), so a handful of scenarios gives an honestly wide interval: with 5 scenarios
    and the plain percentile, two equal schemes got a verdict in 8 % of simulated cases."""
    a = (1 - level) / 2
    if strata < 2:
        return a
    return float(norm.cdf(-np.sqrt(strata / (strata - 1)) * t.ppf(1 - a, strata - 1)))


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 from samples ``x`` ``[..., m]`` and ``y`` ``[..., n]``."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean((-2, -1))


def per_task_improvement(x_tasks: dict, y_tasks: dict) -> dict:
    """task -> P(X > Y) on that task, for the tasks both dicts (task -> runs) hold."""
    return {t: float(_improvement(np.asarray(x_tasks[t], float), np.asarray(y_tasks[t], float)))
            for t in sorted(set(x_tasks) & set(y_tasks))}


def probability_of_improvement(
    x_tasks: dict, y_tasks: dict, reps: int = REPS, seed: int = SEED, level: float = 0.95
) -> tuple[float, float, float, int]:
    """(P(X > Y), low, high, tasks) over the tasks that both ``x_tasks`` and ``y_tasks`` hold
    (dicts task -> runs). The interval is the two-level bootstrap's: the shared tasks are
    drawn with replacement, then each scheme's runs within each drawn task."""
    tasks = sorted(set(x_tasks) & set(y_tasks))
    if not tasks:
        return float("nan"), float("nan"), float("nan"), 0
    rng = np.random.default_rng(seed)
    picked = rng.integers(0, len(tasks), size=(reps, len(tasks))) if len(tasks) > 1 else np.zeros((reps, 1), int)
    point, boot = [], np.zeros((reps, len(tasks)))
    for i, t in enumerate(tasks):  # per scenario seed: its runs resampled for every slot that drew it
        x, y = np.asarray(x_tasks[t], dtype=float), np.asarray(y_tasks[t], dtype=float)
        point.append(_improvement(x, y))
        bx = x[rng.integers(0, len(x), size=(reps, len(tasks), len(x)))]
        by = y[rng.integers(0, len(y), size=(reps, len(tasks), len(y)))]
        boot = np.where(picked == i, _improvement(bx, by), boot)
    a = tail(level, len(tasks))
    low, high = np.quantile(boot.mean(axis=1), [a, 1 - a])
    return float(np.mean(point)), float(low), float(high), len(tasks)
