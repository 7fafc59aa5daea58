"""``python -m rl_uav.report DIR [DIR ...]``: the comparison of every job under the dirs.

Writes into the first DIR: ``results.csv`` (one row per group and metric: IQM and 95 %
two-level bootstrap interval over scenario seeds and runs, the paper's value),
``results.md`` (the readable table, the probability of improvement of RA-QAGC over every
scheme, the paper's pairwise conclusions under each swept setting with the scenario
seeds won, and every failed, missing, stale or invalid job), and the
figures under ``figures/`` as PNG and in the TensorBoard run ``report_tb/``:

- ``fig1_total_throughput``, ``fig5_priority_throughput``: bars with intervals;
- ``fig2_deployments``: final UAV positions of each scheme;
- ``fig3_rate_cdf``: per-user rate CDF by tier;
- ``fig4_sum_rate_over_slots``: RA-QAGC vs iGCVis vs JUTAP over the slots, with bands;
- ``fig6_trajectories``: RA-QAGC's greedy paths (over one mobility cycle when users move);
- ``learning_curves``: training throughput per episode of each learning scheme, with bands.

A multirun that is still running, or was cut short, can be reported: what finished is
used and what did not is listed. Several dirs (a comparison run in parts) are pooled.
Every job is counted once, in one category (finished, failed, invalid, stale, missing;
``rl_uav.reporting.runs``), and the console ends with that count on one line.
The first DIR also gets ``runs.jsonl.gz``, every finished job with its results and training
curve: given in place of a DIR (``report NEW OLD/runs.jsonl.gz MORE``), it brings an earlier
report's jobs back after their folders are gone, and ``python -m rl_uav.report --check ROOT``
rebuilds every table under ROOT from its archive and fails on any difference
(``--rebuild ROOT`` rewrites them; ``rl_uav.reporting.rebuild``).
"""

from __future__ import annotations

if __name__ == "__main__":  # before numpy and torch load: the thread policy (rl_uav.threads)
    from rl_uav.threads import apply_thread_policy

    apply_thread_policy()

import sys
from collections import Counter
from pathlib import Path

import numpy as np

from rl_uav.atomic import atomic_write
from rl_uav.reporting import figures
from rl_uav.reporting.runs import ARCHIVE, ResultsError, RunSet, collect_runs, write_archive
from rl_uav.reporting.stats import iqm_interval
from rl_uav.reporting.tables import HEADLINE, YARDSTICKS, grouped, markdown, paper_name, summary_rows, to_csv, without_algo_keys

FIG4_SCHEMES = ("ra_qagc", "igcvis", "jutap")
CURVE_TAG = "train/total_mbps"


def learning_curve(job_dir: Path, tag: str = CURVE_TAG) -> tuple[np.ndarray, np.ndarray] | None:
    """(episodes, value) of one job's TensorBoard scalar; a resumed run's repeated steps keep their last value."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = [p for p in job_dir.iterdir() if p.is_dir() and any(p.glob("events.out.tfevents.*"))] if job_dir.is_dir() else []
    points: dict[int, float] = {}
    for d in tb:
        acc = EventAccumulator(str(d), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            for e in sorted(acc.Scalars(tag), key=lambda e: e.wall_time):
                points[e.step] = e.value
    if not points:
        return None
    steps = np.array(sorted(points))
    return steps, np.array([points[s] for s in steps])


def curve_points(job_dir: Path) -> list | None:
    """:func:`learning_curve` as ``[[episode, value], ...]`` (what a job keeps, and the archive holds)."""
    curve = learning_curve(job_dir)
    return None if curve is None else [[int(a), float(b)] for a, b in zip(*curve)]


FIGURE_REPS = 2000  # a band is drawn, not printed: a fixed bootstrap, whose Monte Carlo error a line width hides


def _band(runs_by_task: dict[int, list[np.ndarray]]):
    """IQM and 95 % two-level interval per index of equal-length curves (tasks, then runs)."""
    return iqm_interval([np.stack(v) for v in runs_by_task.values()], reps=FIGURE_REPS)


def _primary_setting(groups) -> str:
    counts = Counter()
    for (_, setting), results in groups.items():
        counts[setting] += len(results)
    return counts.most_common(1)[0][0]


def best_learner_and_tracker(groups, rows: list[dict]) -> dict[str, dict] | None:
    """{title: results} of the learner with the best time-averaged IQM in a moving-users setting
    that has a tracker, and of the tracker, on the same (first) scenario seed; None if there is none."""
    best = None
    for r in rows:
        if r["metric"] != HEADLINE or r["scheme"] in YARDSTICKS or ("tracker", without_algo_keys(r["setting"])) not in groups:
            continue
        res = groups[r["scheme"], r["setting"]]
        if "users_xy_slots" in res[0] and res[0].get("episodes", 0) > 0 and (best is None or r["iqm"] > best["iqm"]):
            best = r
    if best is None:
        return None
    learner, tracker = groups[best["scheme"], best["setting"]], groups["tracker", without_algo_keys(best["setting"])]
    seed = min(int(r.get("scenario_seed", 0)) for r in tracker)
    pick = [next((r for r in res if int(r.get("scenario_seed", 0)) == seed), None) for res in (learner, tracker)]
    if None in pick:
        return None
    where = f"{without_algo_keys(best['setting']) or 'default'}, scenario seed {seed}"
    own = ", ".join(kv for kv in best["setting"].split(", ") if kv.startswith("algo."))
    return {f"{paper_name(best['scheme'])} {own} (best learner; {where})": pick[0], f"tracker ({where})": pick[1]}


def make_figures(runs: RunSet, rows: list[dict]) -> dict:
    groups = grouped(runs)
    setting = _primary_setting(groups)
    mine = {scheme: res for (scheme, s), res in groups.items() if s == setting}
    note = f" ({setting})" if setting else ""
    made = {
        "fig1_total_throughput": figures.throughput_bars(rows, "time_avg.total_mbps", "Total throughput, time-averaged"),
        "fig5_priority_throughput": figures.throughput_bars(rows, "time_avg.priority_mbps", "Priority-user throughput, time-averaged"),
    }
    first_task = min(int(r.get("scenario_seed", 0)) for res in mine.values() for r in res)
    examples = {paper_name(s): next((r for r in res if int(r.get("scenario_seed", 0)) == first_task), res[0])
                for s, res in mine.items() if "trajectory_xy" in res[0]}
    if examples:
        made["fig2_deployments"] = figures.deployment_panels(examples)
    cdf = {paper_name(s): (np.array([r["time_avg"]["per_user_mbps"] for r in res]), np.array([r["priority"] for r in res], dtype=bool))
           for s, res in mine.items() if all("priority" in r for r in res)}
    if cdf:
        made["fig3_rate_cdf"] = figures.rate_cdf_by_scheme(cdf)
    slot_curves = {}
    for s in FIG4_SCHEMES:
        if s in mine:
            by_task: dict[int, list] = {}
            for r in mine[s]:
                by_task.setdefault(int(r.get("scenario_seed", 0)), []).append(np.asarray(r["per_slot_total_mbps"]))
            mid, low, high = _band(by_task)
            slot_curves[paper_name(s)] = (np.arange(1, len(mid) + 1), mid, low, high)
    if slot_curves:
        made["fig4_sum_rate_over_slots"] = figures.curves_with_bands(slot_curves, "slot", "total throughput [Mbps]", "Sum rate over the slots (greedy)" + note)
    # Fig. 6: with moving users and a tracker, the best learner's paths beside the tracker's over
    # one cycle; else RA-QAGC with moving users if any setting has them, else the primary setting's
    pair = best_learner_and_tracker(groups, rows)
    moving = [r for (scheme, _), res in groups.items() if scheme == "ra_qagc" for r in res if "users_xy_slots" in r]
    fig6 = moving[0] if moving else (mine.get("ra_qagc") or next(iter(mine.values())))[0]
    if pair:
        made["fig6_trajectories"] = figures.trajectories_side_by_side(pair)
    elif "trajectory_xy" in fig6:
        cycle = " over one mobility cycle" if "users_xy_slots" in fig6 else " (static users)"
        made["fig6_trajectories"] = figures.trajectory_of_results(fig6, title=f"{paper_name(fig6.get('scheme', ''))} trajectories{cycle}")
    learning = {}
    swept = runs.swept_keys()
    for job in runs.finished:
        scheme, s = runs.group_of(job, swept)
        if s != setting or job.results.get("episodes", 0) == 0:
            continue
        if job.curve:
            curve = (np.array([a for a, _ in job.curve]), np.array([b for _, b in job.curve]))
            learning.setdefault(scheme, {}).setdefault(int(job.results.get("scenario_seed", 0)), []).append(curve)
    curves = {}
    for scheme, by_task in learning.items():
        n = min(len(c[0]) for cs in by_task.values() for c in cs)  # runs cut short are cropped to the shortest
        mid, low, high = _band({t: [c[1][:n] for c in cs] for t, cs in by_task.items()})
        curves[paper_name(scheme)] = (next(iter(by_task.values()))[0][0][:n], mid, low, high)
    if curves:
        made["learning_curves"] = figures.curves_with_bands(curves, "training episode", "training throughput [Mbps]", "Learning curves" + note)
    return made


def write_report(out: Path, runs: RunSet) -> tuple[str, int]:
    """results.csv, results.md, the archive and the figures of ``runs`` into ``out``; (the
    markdown, the number of figures). Raises ResultsError for a row that would mix setting hashes."""
    rows = summary_rows(runs)
    text = markdown(runs, rows)
    table = to_csv(rows)
    atomic_write(out / "results.csv", lambda tmp: Path(tmp).write_text(table))
    atomic_write(out / "results.md", lambda tmp: Path(tmp).write_text(text + "\n"))
    for job in runs.finished:  # each job's tb/ read once: the archive and the figures use the curve
        if job.curve is None:  # (an archived job brought its own)
            job.curve = curve_points(job.path)
    atomic_write(out / ARCHIVE, lambda tmp: write_archive(runs, Path(tmp)))
    made = make_figures(runs, rows)
    from torch.utils.tensorboard import SummaryWriter

    with SummaryWriter(str(out / "report_tb")) as writer:
        for name, fig in made.items():
            writer.add_figure(f"report/{name}", fig, close=False)
            figures.save(fig, out / "figures" / f"{name}.png")
    return text, len(made)


USAGE = ("usage: python -m rl_uav.report DIR [DIR ...]   (writes results.csv, results.md, runs.jsonl.gz and figures/ into the "
         "first DIR; a DIR may be an earlier report's runs.jsonl.gz)\n"
         "       python -m rl_uav.report --check ROOT     (rebuilds every table under ROOT from its runs.jsonl.gz; exit 1 on a difference)\n"
         "       python -m rl_uav.report --rebuild ROOT   (rewrites every report under ROOT from its runs.jsonl.gz)")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 2 and argv[0] in ("--check", "--rebuild"):
        from rl_uav.reporting import rebuild

        return rebuild.main(argv[0], Path(argv[1]))
    if not argv or any(a.startswith("-") for a in argv):
        print(USAGE, file=sys.stderr)
        return 2
    # a first DIR that does not exist yet is only where the report goes (when others are given)
    roots = argv[1:] if len(argv) > 1 and not Path(argv[0]).exists() else argv
    try:
        runs = collect_runs(*roots)
    except (FileNotFoundError, ResultsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not runs.finished:
        print(f"error: no finished job (results.json) under {', '.join(argv)}; {runs.summary()}", file=sys.stderr)
        return 2
    out = Path(argv[0])
    if out.is_file():
        print(f"error: {out}: the first argument is the folder the report goes to, not a file", file=sys.stderr)
        return 2
    from rl_uav.experiment import runlock

    try:  # one report at a time into a folder; a killed report's lock is taken over (a report is redone whole)
        runlock.acquire(out, runlock.REPORT_LOCK, field="the report folder")
    except runlock.FolderBusy as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        text, made = write_report(out, runs)
    except ResultsError as e:  # a row that would mix setting hashes
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        runlock.release(out, runlock.REPORT_LOCK)
    print(text)
    print(f"\njobs: {runs.summary()}")
    print(f"wrote {out / 'results.csv'}, {out / 'results.md'} and {made} figures under {out / 'figures'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
