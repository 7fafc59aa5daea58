"""The normalised score of a run and the statistics of a scorecard.

s = (U - U_random_moves) / (U_unit - U_random_moves), on the time-averaged weighted
utility U (``time_avg.utility`` of results.json), where both normalisers ran on the task's
reference graph with the run's scenario seed *and* learning seed: the same users, the
same fixed starts and the same fading draws (the evaluation's are seeded by the learning
seed), so a normaliser scores exactly 0 or 1 on its own runs. The unit is ``static_best``;
in a city task, ``static_best+city_map`` (the best held deployment planned on the true city).

Per task: the IQM over runs with the two-level (scenario seeds, then runs) bootstrap
interval of ``rl_uav.reporting.stats``. Over tasks: the IQM of all scores pooled (rliable's
``aggregate_iqm`` on the runs x tasks matrix) with a stratified bootstrap (runs resampled
within each task, as rliable's ``StratifiedBootstrap``); the probability of improvement is
the mean over shared tasks of P(X > Y) (rliable's ``probability_of_improvement``).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from rl_uav.reporting import stats
from rl_uav.reporting.schemes import CITY_MAP  # a planner given the true city: an upper reference

ZERO, UNIT = "random_moves", "static_best"
#: the reference lines (planners that know the model), in the order a leaderboard lists them;
#: in a city the textbook-model planners, and the same planners given the city above them
REFERENCES = ["oracle", "tracker", "tracker_velocity", "tracker_hold", "static_best", "static_best_hold", "random_moves"]
REFERENCES = [f"{n}{CITY_MAP}" for n in REFERENCES if n != ZERO] + REFERENCES
# the planners that know only the past: what every learner is compared to first
CAUSAL = ("tracker_hold", "tracker_velocity")


def normalisers(records: list[dict], reference_graph: dict[str, str], units: dict[str, str] | None = None) -> dict:
    """(task hash, scenario seed, seed) -> (U_random_moves, U_unit), from the normaliser runs on
    each task's reference graph (``reference_graph``: task hash -> graph name; ``units``: task
    hash -> the unit's row, ``static_best`` where not given)."""
    units = units or {}
    found: dict = defaultdict(dict)
    for r in records:
        name = scheme_id(r, reference_graph)
        unit = units.get(r["task_hash"], UNIT)
        if name in (ZERO, unit):
            found[(r["task_hash"], r["scenario_seed"], r["seed"])][ZERO if name == ZERO else UNIT] = r["utility"]
    return {k: (v[ZERO], v[UNIT]) for k, v in found.items() if ZERO in v and UNIT in v}


def scheme_id(r: dict, reference_graph: dict[str, str]) -> str:
    """A record's row: a yardstick on its task's reference graph by its own name (whatever
    that graph is called), every other run by its scheme (``named_scheme``)."""
    base = r["scheme"].split("@")[0]
    if base in REFERENCES:  # on another of the task's graphs: a row of its own, never the reference's
        return base if r["graph"] == reference_graph.get(r["task_hash"]) else f"{base}@{r['graph']}"
    return r["scheme"]


def normalised(utility: float, zero: float, unit: float) -> float:
    span = unit - zero
    return float((utility - zero) / span) if span > 0 else float("nan")


def scores(records: list[dict], norms: dict, reference_graph: dict[str, str]) -> dict:
    """scheme -> task -> scenario seed -> [scores]; runs without their normalisers are left out."""
    out: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in records:
        key = (r["task_hash"], r["scenario_seed"], r["seed"])
        if key in norms:
            out[scheme_id(r, reference_graph)][r["task"]][r["scenario_seed"]].append(normalised(r["utility"], *norms[key]))
    return out


def task_iqm(by_seed: dict) -> dict:
    """IQM score of one task's runs with its two-level interval and n."""
    strata = [np.asarray(by_seed[s], dtype=float) for s in sorted(by_seed)]
    point, low, high = stats.iqm_interval(strata)
    return {"iqm": float(point), "low": float(low), "high": float(high), "n": int(sum(len(s) for s in strata))}


def aggregate_iqm(per_task: dict, reps: int = stats.REPS, seed: int = stats.SEED, level: float = 0.95) -> dict:
    """IQM of every run's score over the tasks pooled, with a stratified bootstrap interval
    (each task's runs resampled with replacement within the task); NaN with one run."""
    columns = [np.concatenate([np.asarray(v, float) for v in per_task[t].values()]) for t in sorted(per_task)]
    pooled = np.concatenate(columns)
    point = float(stats.iqm(pooled))
    if max(len(c) for c in columns) < 2:  # one run per task: nothing to resample
        return {"iqm": point, "low": float("nan"), "high": float("nan"), "n": int(len(pooled)), "tasks": len(columns)}
    rng = np.random.default_rng(seed)
    boot = np.concatenate([c[rng.integers(0, len(c), size=(reps, len(c)))] for c in columns], axis=1)  # [R, n]
    low, high = np.quantile(stats.iqm(boot, axis=1), [(1 - level) / 2, (1 + level) / 2])
    return {"iqm": point, "low": float(low), "high": float(high), "n": int(len(pooled)), "tasks": len(columns)}


def improvement(x: dict, y: dict) -> dict:
    """P(X > Y) over the tasks both schemes ran (task -> scenario seed -> scores), with the
    interval of a bootstrap over those tasks and the runs within them."""
    xt = {t: np.concatenate([np.asarray(v, float) for v in x[t].values()]) for t in x}
    yt = {t: np.concatenate([np.asarray(v, float) for v in y[t].values()]) for t in y}
    p, low, high, n = stats.probability_of_improvement(xt, yt)
    return {"poi": p, "low": low, "high": high, "tasks": n}


TAUS = np.linspace(-0.5, 1.5, 81)


def profile(per_task: dict, taus: np.ndarray = TAUS) -> np.ndarray:
    """The performance profile: for each tau, the fraction of runs with s > tau, averaged over
    tasks (each task weighs the same, as rliable's run-score distributions)."""
    fractions = [(np.concatenate([np.asarray(v, float) for v in per_task[t].values()])[:, None] > taus).mean(0) for t in sorted(per_task)]
    return np.mean(fractions, axis=0)


def utilities_by_pair(runs: list[dict], task: str, row: str, ref: dict) -> dict:
    """(scenario seed, seed) -> U of row ``row``'s runs on ``task`` (``ref``: task hash -> reference graph)."""
    return {(r["scenario_seed"], r["seed"]): r["utility"] for r in runs if r["task"] == task and scheme_id(r, ref) == row}


def utility_ratio(num: dict, den: dict) -> tuple[str, float]:
    """The IQM of U_num / U_den over the seed pairs both ran, with its two-level interval
    (strata: scenario seeds), as ``IQM [low, high] (n)``; and the interval's low end."""
    pairs = sorted(set(num) & set(den))
    if not pairs:
        return "-", float("nan")
    by: dict = {}
    for s, seed in pairs:
        by.setdefault(s, []).append(num[(s, seed)] / den[(s, seed)])
    point, low, high = (float(x) for x in stats.iqm_interval([by[s] for s in sorted(by)]))

    def num(x):  # one scenario seed has no between-scenario spread: no interval
        return "n/a" if np.isnan(x) else f"{x:.3f}"

    return f"{num(point)} [{num(low)}, {num(high)}] ({len(pairs)})", low
