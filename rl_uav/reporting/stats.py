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

The bounds are quantiles of the bootstrap replicates at a small tail (about 0.9 % at ten
scenarios, see ``tail``), so their Monte Carlo error is large at a few thousand
replicates. With a ``tolerance`` (the report gives 0.1 Mbps, 0.005 for fractions)
replicates are added in vectorised chunks until the estimated Monte Carlo standard
error of each bound, sqrt(a (1 - a) / R) / f(q_a) with the density f read off the
replicates' own quantiles, is a quarter of the tolerance; the count used is returned
(``interval_with_replicates``) and printed by the report.

The probability of improvement P(X > Y) is the Mann-Whitney statistic on each task
(ties count one half), averaged over the tasks both schemes ran on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.stats import norm, t, trim_mean

REPS = 50_000  # replicates of a fixed-size bootstrap, and the first chunk of an adaptive one
MAX_REPS = 2_000_000  # an adaptive bootstrap stops here whatever its error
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


def _equal_size_samples(strata: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``two_level_samples`` for strata of one size ``[S, n, ...]``: no padding, no NaN."""
    S, n = strata.shape[:2]
    picked = rng.integers(0, S, size=(reps, S)) if S > 1 else np.zeros((reps, 1), int)
    flat = picked[..., None] * n + rng.integers(0, n, size=(reps, S, n))
    return strata.reshape(S * n, *strata.shape[2:])[flat.reshape(reps, S * n)]


def _iqm_replicates(strata: list[np.ndarray], reps: int, rng: np.random.Generator) -> np.ndarray:
    """``[reps, ...]``: the IQM of each two-level bootstrap replicate."""
    if len({len(s) for s in strata}) == 1:
        x = np.sort(_equal_size_samples(np.stack(strata), reps, rng), axis=1)
        n = x.shape[1]
        cut = int(np.floor(CUT * n))
        return x[:, cut:n - cut].mean(axis=1)
    return _nan_iqm(two_level_samples(strata, reps, rng))


def monte_carlo_error(boot: np.ndarray, a: float) -> np.ndarray:
    """The standard error of the ``a`` and ``1 - a`` quantiles of ``boot`` (axis 0) as estimates
    of the bootstrap distribution's: sqrt(a (1 - a) / R) / f(q), where 1 / f(q) is read as
    (q(a + h) - q(a - h)) / 2h from the replicates themselves (h = a / 2). ``[2, ...]``."""
    h = a / 2
    q = np.quantile(boot, [a - h, a + h, 1 - a - h, 1 - a + h], axis=0)
    spread = np.stack([q[1] - q[0], q[3] - q[2]]) / (2 * h)
    return np.sqrt(a * (1 - a) / len(boot)) * spread


def _adaptive(draw, reps: int, a: float, tolerance: float | None, max_reps: int, chunk: int) -> np.ndarray:
    """Replicates from ``draw(n)`` in chunks: ``reps`` of them, then, with a ``tolerance``, as
    many more as the Monte Carlo error of the bounds asks (a quarter of the tolerance), up to
    ``max_reps``."""
    parts = [draw(min(chunk, reps - done)) for done in range(0, reps, chunk)]
    boot = np.concatenate(parts)
    while tolerance is not None and len(boot) < max_reps:
        err = float(np.nanmax(monte_carlo_error(boot, a)))
        if not err > tolerance / 4:
            break
        want = min(max_reps, int(np.ceil(len(boot) * (err / (tolerance / 4)) ** 2 * 1.1)))
        more = [draw(min(chunk, want - done)) for done in range(len(boot), want, chunk)]
        boot = np.concatenate([boot, *more])
    return boot


def interval_with_replicates(strata: Sequence[np.ndarray], reps: int = REPS, seed: int = SEED, level: float = 0.95,
                             tolerance: float | None = None, max_reps: int = MAX_REPS) -> tuple:
    """(IQM, low, high, replicates): ``iqm_interval`` with the number of bootstrap replicates it
    used (0 without an interval); with ``tolerance`` the bounds' Monte Carlo error is held to
    a quarter of it (see the module's docstring)."""
    strata = [np.asarray(s, dtype=float) for s in strata if len(s)]
    if not strata:
        raise ValueError("iqm_interval: no runs")
    pooled = np.concatenate(strata, axis=0)
    point = iqm(pooled, axis=0)
    if len(pooled) == 1:
        nan = np.full_like(point, np.nan)
        return point, nan, nan, 0
    rng = np.random.default_rng(seed)
    per_rep = pooled.size * len(strata)  # values drawn per replicate (sizes unequal: padded to the largest)
    chunk = max(1000, 20_000_000 // max(per_rep, 1))
    a = tail(level, len(strata))
    boot = _adaptive(lambda n: _iqm_replicates(strata, n, rng), reps, a, tolerance, max_reps, chunk)
    low, high = np.quantile(boot, [a, 1 - a], axis=0)
    return point, low, high, len(boot)


def iqm_interval(strata: Sequence[np.ndarray], reps: int = REPS, seed: int = SEED, level: float = 0.95,
                 tolerance: float | None = None) -> tuple:
    """(IQM, low, high) of the runs in ``strata`` (a list of arrays ``[n_s, ...]``, one per
    scenario seed); the interval is the two-level bootstrap's, NaN with a single run.

    Trailing dimensions (e.g. slots of a curve) are estimated independently, vectorised.
    """
    return interval_with_replicates(strata, reps, seed, level, tolerance)[:3]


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


def _padded(tasks: list, runs: dict) -> tuple[np.ndarray, np.ndarray]:
    """``[S, n_max]`` runs of each task, NaN-padded, and ``[S]`` their counts."""
    sizes = np.array([len(runs[t]) for t in tasks])
    out = np.full((len(tasks), int(sizes.max())), np.nan)
    for i, t in enumerate(tasks):  # a loop over scenario seeds (a handful), not runs
        out[i, : sizes[i]] = np.asarray(runs[t], dtype=float)
    return out, sizes


def _improvement_replicates(x: np.ndarray, nx: np.ndarray, y: np.ndarray, ny: np.ndarray, reps: int,
                            rng: np.random.Generator) -> np.ndarray:
    """``[reps]``: the mean over drawn tasks of P(X > Y) on the runs drawn within each."""
    S = len(nx)
    picked = rng.integers(0, S, size=(reps, S)) if S > 1 else np.zeros((reps, 1), int)

    def draw(padded, sizes):
        n = sizes[picked]
        idx = np.floor(rng.random((reps, S, padded.shape[1])) * n[..., None]).astype(int)
        v = padded[picked[..., None], idx]
        v[np.arange(padded.shape[1]) >= n[..., None]] = np.nan  # a NaN compares neither > nor ==: counts 0
        return v, n

    (bx, mx), (by, my) = draw(x, nx), draw(y, ny)
    diff = bx[..., :, None] - by[..., None, :]
    p = ((diff > 0) + 0.5 * (diff == 0)).sum((-2, -1)) / (mx * my)
    return p.mean(axis=1)


def probability_of_improvement(
    x_tasks: dict, y_tasks: dict, reps: int = REPS, seed: int = SEED, level: float = 0.95, tolerance: float | None = None
) -> tuple[float, float, float, int]:
    """(P(X > Y), low, high, tasks) over the tasks that both ``x_tasks`` and ``y_tasks`` hold
    (dicts task -> runs). The interval is the two-level bootstrap's: the shared tasks are
    drawn with replacement, then each scheme's runs within each drawn task (vectorised over
    replicates and tasks); ``tolerance`` as in ``interval_with_replicates``."""
    return improvement_with_replicates(x_tasks, y_tasks, reps, seed, level, tolerance)[:4]


def improvement_with_replicates(x_tasks: dict, y_tasks: dict, reps: int = REPS, seed: int = SEED, level: float = 0.95,
                                tolerance: float | None = None, max_reps: int = MAX_REPS) -> tuple:
    """``probability_of_improvement`` and the number of replicates it used."""
    tasks = sorted(set(x_tasks) & set(y_tasks))
    if not tasks:
        return float("nan"), float("nan"), float("nan"), 0, 0
    point = float(np.mean([_improvement(np.asarray(x_tasks[t], float), np.asarray(y_tasks[t], float)) for t in tasks]))
    rng = np.random.default_rng(seed)
    (x, nx), (y, ny) = _padded(tasks, x_tasks), _padded(tasks, y_tasks)
    chunk = max(1000, 20_000_000 // (len(tasks) * x.shape[1] * y.shape[1]))
    a = tail(level, len(tasks))
    boot = _adaptive(lambda n: _improvement_replicates(x, nx, y, ny, n, rng), reps, a, tolerance, max_reps, chunk)
    low, high = np.quantile(boot, [a, 1 - a])
    return point, float(low), float(high), len(tasks), len(boot)
