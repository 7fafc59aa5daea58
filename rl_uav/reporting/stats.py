"""Aggregate statistics over runs, following rliable's protocol (Agarwal et al., 2021).

Runs are grouped into strata (tasks: one per scenario seed). The point estimate is
the interquartile mean (IQM) of all runs; its 95 % interval is a percentile interval
of the stratified bootstrap, which resamples runs with replacement *within* each
stratum, so the spread between scenarios is not mistaken for learning noise.
The probability of improvement P(X > Y) is the Mann-Whitney statistic on each task
(ties count one half), averaged over the tasks both schemes ran on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.stats import trim_mean

REPS = 2000
SEED = 0  # the bootstrap is seeded: one set of runs always gives one report


def iqm(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean, 25 % cut each side)."""
    return trim_mean(np.asarray(x, dtype=float), 0.25, axis=axis)


def _stratified_samples(strata: Sequence[np.ndarray], reps: int, rng: np.random.Generator) -> np.ndarray:
    """``[reps, n, ...]``: each replicate draws n_s runs with replacement from each stratum s."""
    parts = []
    for s in strata:
        s = np.asarray(s, dtype=float)
        idx = rng.integers(0, len(s), size=(reps, len(s)))
        parts.append(s[idx])
    return np.concatenate(parts, axis=1)


def iqm_interval(strata: Sequence[np.ndarray], reps: int = REPS, seed: int = SEED, level: float = 0.95) -> tuple:
    """(IQM, low, high) of the runs in ``strata`` (a list of arrays ``[n_s, ...]``).

    Trailing dimensions (e.g. slots of a curve) are estimated independently, vectorised.
    """
    strata = [np.asarray(s, dtype=float) for s in strata if len(s)]
    if not strata:
        raise ValueError("iqm_interval: no runs")
    pooled = np.concatenate(strata, axis=0)
    point = iqm(pooled, axis=0)
    if len(pooled) == 1:
        return point, point, point
    boot = iqm(_stratified_samples(strata, reps, np.random.default_rng(seed)), axis=1)
    a = (1 - level) / 2
    low, high = np.quantile(boot, [a, 1 - a], axis=0)
    return point, low, high


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 from samples ``x`` ``[..., m]`` and ``y`` ``[..., n]``."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean((-2, -1))


def probability_of_improvement(
    x_tasks: dict, y_tasks: dict, reps: int = REPS, seed: int = SEED, level: float = 0.95
) -> tuple[float, float, float, int]:
    """(P(X > Y), low, high, tasks) over the tasks that both ``x_tasks`` and ``y_tasks`` hold
    (dicts task -> runs). The interval resamples the runs of each scheme within each task."""
    tasks = sorted(set(x_tasks) & set(y_tasks))
    if not tasks:
        return float("nan"), float("nan"), float("nan"), 0
    rng = np.random.default_rng(seed)
    point, boots = [], []
    for t in tasks:
        x, y = np.asarray(x_tasks[t], dtype=float), np.asarray(y_tasks[t], dtype=float)
        point.append(_improvement(x, y))
        bx = x[rng.integers(0, len(x), size=(reps, len(x)))]
        by = y[rng.integers(0, len(y), size=(reps, len(y)))]
        boots.append(_improvement(bx, by))
    boot = np.mean(boots, axis=0)
    a = (1 - level) / 2
    low, high = np.quantile(boot, [a, 1 - a])
    return float(np.mean(point)), float(low), float(high), len(tasks)
