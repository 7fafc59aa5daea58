"""The comparison's tables, made from saved jobs (``runs.RunSet``), never from live objects.

One row per group and metric: a group is a scheme plus every swept setting that is not
a seed (so two channel models are never averaged into one row); runs are grouped by
scenario seed, the unit the intervals resample (``stats``).
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter, defaultdict

import numpy as np

from rl_uav.progress import bar
from rl_uav.reporting.power import detectable_gap
from rl_uav.reporting.runs import Job, ResultsError, RunSet
from rl_uav.reporting.schemes import BEHAVIOUR, PAPER, PAPER_CLAIMS, SCHEMES, is_paper_setting, scheme_rank
from rl_uav.reporting.stats import MAX_REPS, improvement_with_replicates, interval_with_replicates, per_task_improvement

# the Monte Carlo error allowed in a bound (a quarter of it is the standard error aimed at):
# 0.1 Mbps for rates, 0.005 for fractions and probabilities, 1 % of the value otherwise (timings)
MBPS_TOLERANCE, FRACTION_TOLERANCE, RELATIVE_TOLERANCE = 0.1, 0.005, 0.01
FIRST_REPS = 20_000  # the first chunk of every table's bootstrap

# results.json paths (and three derived from the per-user rates and tiers)
METRICS = [
    "final.total_mbps", "final.priority_mbps", "time_avg.total_mbps", "time_avg.priority_mbps",
    "time_avg.median_rate_priority_mbps", "time_avg.median_rate_normal_mbps", "time_avg.rate_p5_mbps",
    "final.outage_fraction", "final.jain", "time_avg.outage_fraction", "time_avg.jain", "train_seconds",
    "env_steps_per_second",
]
HEADLINE = "time_avg.total_mbps"

# settings a graph does not read: a scheme on that graph, absent under such a setting, is
# compared through its default-setting runs, which are the same jobs (the grid condenser
# uses only the area, the hop and graph.grid_spacing_m;
# test_the_grid_graph_reads_no_prescreen_or_chains_setting checks it)
IGNORED_BY_GRAPH = {"grid": ("graph.prescreen", "graph.chains")}


def paper_name(scheme: str) -> str:
    """The paper's name of a scheme id, or of ``<algo>@<graph>`` (a run without +experiment)."""
    if scheme.endswith(BEHAVIOUR):
        return f"{paper_name(scheme.removesuffix(BEHAVIOUR))}, behaviour policy"
    if scheme in SCHEMES:
        return SCHEMES[scheme][0]
    if scheme.count("@") == 2:  # a named scheme whose algo or graph an override changed
        name, algo, graph = scheme.split("@")
        return f"extra: {paper_name(name).removeprefix('extra: ')} with algo={algo}, graph={graph}"
    if "@" in scheme:
        return scheme_name(*scheme.split("@", 1))
    return f"extra: {scheme}"


def scheme_name(algo: str, graph: str) -> str:
    """The paper's name of an (algo, graph) pair, or ``extra: <algo> on <graph>``."""
    for name, a, g in SCHEMES.values():
        if (a, g) == (algo, graph) and not name.startswith("extra"):
            return name
    return f"extra: {algo} on {graph}"


def metric(results: dict, path: str) -> float:
    """One metric of a results.json: a dotted path, or a statistic of the per-user rates."""
    if path == "train_seconds" and not results.get("episodes"):
        return math.nan  # a scheme that does not train has no training time (not a 0 [0, 0] interval)
    if path == "env_steps_per_second":  # of the training loop: one step of one environment
        steps = results["episodes"] * len(results["per_slot_total_mbps"])
        return steps / results["train_seconds"] if steps and results["train_seconds"] > 0 else math.nan
    part, _, key = path.partition(".")
    if key.startswith(("median_rate_", "rate_p5")):
        rates = np.asarray(results[part]["per_user_mbps"], dtype=float)
        if key == "rate_p5_mbps":
            return float(np.quantile(rates, 0.05))
        prio = np.asarray(results.get("priority", []), dtype=bool)
        if prio.shape != rates.shape:
            return math.nan  # older results.json without the tiers
        tier = rates[prio] if key == "median_rate_priority_mbps" else rates[~prio]
        return float(np.median(tier)) if len(tier) else math.nan
    value = results
    try:
        for p in path.split("."):
            value = value[p]
        return float(value)
    except (KeyError, TypeError, ValueError):
        return math.nan  # a record without that metric (read_job has refused null and non-numbers)


def paper_value(scheme: str, path: str, config: dict | None = None):
    """The paper's value of a metric, "" unless the runs (their ``config``) are on the paper's own setting."""
    from rl_uav.reporting.runs import _resolved

    if config is not None and not is_paper_setting(_resolved(config)):
        return ""
    key = path.partition(".")[2] or path
    return PAPER.get(scheme, {}).get(key, "")


def tolerance(path: str, value: float) -> float:
    """The Monte Carlo error a bound of ``path`` may carry (see MBPS_TOLERANCE)."""
    if path.endswith("_mbps"):
        return MBPS_TOLERANCE
    if path.endswith(("fraction", "jain")):
        return FRACTION_TOLERANCE
    return max(RELATIVE_TOLERANCE * abs(value), 1e-9)


def _sort_key(group):
    scheme, setting = group
    return (setting, scheme_rank(scheme), scheme)


def grouped_jobs(runs: RunSet) -> dict[tuple[str, str], list[Job]]:
    """(scheme, setting) -> the finished jobs, in the report's order. A row is one setting
    hash (formed from each job's resolved config): its label is the swept overrides most of
    its jobs carry (a job whose overrides.yaml misses one joins its setting's row, and
    ``placement_notes`` says so); two setting hashes under one label (configs that differ
    where no override says) are refused in one line (ResultsError)."""
    return _grouping(runs)[0]


def placement_notes(runs: RunSet) -> list[str]:
    """One line per finished job whose overrides.yaml does not name the row its config puts it in."""
    return _grouping(runs)[1]


def _grouping(runs: RunSet):
    swept = runs.swept_keys()
    by_hash: dict[tuple, list[Job]] = defaultdict(list)
    for job in runs.finished:
        by_hash[job.scheme, job.setting].append(job)
    groups: dict[tuple[str, str], list[Job]] = {}
    notes = []
    for (scheme, setting_hash), jobs in by_hash.items():
        labels = Counter(runs.group_of(j, swept)[1] for j in jobs)
        label = max(labels, key=lambda lab: (labels[lab], len(lab)))  # a tie: the label that says more
        for j in jobs:
            own = runs.group_of(j, swept)[1]
            if own != label:
                notes.append(f"{j.path}: its overrides.yaml says setting '{own or 'default'}', its config is that of "
                             f"'{label or 'default'}' ({setting_hash[:12]}): counted there")
        if (scheme, label) in groups:
            fewer, more = sorted((jobs, groups[scheme, label]), key=len)
            odd, like = fewer[0], more[0]  # name a job of the smaller hash: the likelier odd one
            raise ResultsError(
                f"row {scheme} ({label or 'default'}) mixes 2 setting hashes: {odd.path} ({odd.setting[:12]}) differs from "
                f"{like.path} ({like.setting[:12]}) in {_differing_keys(odd, like)}, which their overrides.yaml do not tell "
                "apart; report them separately or rerun the odd jobs")
        groups[scheme, label] = jobs
    return dict(sorted(groups.items(), key=lambda kv: _sort_key(kv[0]))), notes


def _flat(tree, prefix=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _flat(v, f"{prefix}{k}.")
    else:
        yield prefix[:-1], tree


def _differing_keys(a: Job, b: Job, most: int = 3) -> str:
    """The config keys (seeds and bookkeeping aside) where two jobs differ, as ``key (x vs y)``."""
    from rl_uav.experiment.results import BOOKKEEPING, SEED_KEYS
    from rl_uav.reporting.runs import _resolved

    fa, fb = (dict(_flat(_resolved(j.config))) if j.config else {} for j in (a, b))
    skip = (*SEED_KEYS, *BOOKKEEPING)
    keys = [k for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k) and not any(k == s or k.startswith(s + ".") for s in skip)]
    if not keys:
        return "their records (setting_sha256)"
    more = f" and {len(keys) - most} more" if len(keys) > most else ""
    return ", ".join(f"{k} ({fa.get(k)} vs {fb.get(k)})" for k in keys[:most]) + more


def grouped(runs: RunSet) -> dict[tuple[str, str], list[dict]]:
    """(scheme, setting) -> the finished jobs' results, in the report's order (``grouped_jobs``)."""
    return {g: [j.results for j in jobs] for g, jobs in grouped_jobs(runs).items()}


def by_task(results: list[dict], path: str) -> dict[int, list[float]]:
    """Scenario seed (the stratum) -> the runs' values of ``path``."""
    tasks = defaultdict(list)
    for r in results:
        v = metric(r, path)
        if not math.isnan(v):
            tasks[int(r["scenario_seed"])].append(v)
    return dict(tasks)


def summary_rows(runs: RunSet, metrics=METRICS) -> list[dict]:
    """One row per group and metric: IQM and its 95 % two-level bootstrap interval (NaN for a
    single run), with the replicates it took to hold the bounds' Monte Carlo error to the
    metric's ``tolerance``."""
    rows = []
    groups = grouped_jobs(runs)
    for (scheme, setting), jobs in bar(groups.items(), total=len(groups), desc="report: bootstrap intervals", unit="group"):
        results = [j.results for j in jobs]
        for path in metrics:
            tasks = by_task(results, path)
            if not tasks:
                continue
            values = np.concatenate([np.asarray(v) for v in tasks.values()])
            point, low, high, reps = interval_with_replicates(list(tasks.values()), reps=FIRST_REPS,
                                                              tolerance=tolerance(path, float(np.mean(values))))
            rows.append({
                "scheme": scheme, "name": paper_name(scheme), "setting": setting, "metric": path,
                "runs": len(values), "tasks": len(tasks), "iqm": float(point), "ci_low": float(low), "ci_high": float(high),
                "mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                "paper": paper_value(scheme, path, jobs[0].config), "replicates": reps,
            })
    return rows


def improvement_rows(runs: RunSet, reference: str = "ra_qagc", metrics=("time_avg.total_mbps", "final.total_mbps")) -> list[dict]:
    """P(reference > other) for every other scheme in the same setting, per metric."""
    groups = grouped(runs)
    rows = []
    settings = sorted({s for _, s in groups})
    for setting in settings:
        if (reference, setting) not in groups:
            continue
        for scheme in sorted({s for s, _ in groups}, key=lambda s: _sort_key((s, ""))):
            results, borrowed = runs_under(groups, scheme, setting)
            if scheme == reference or results is None:
                continue
            for path in metrics:
                rows.append({"setting": setting, "metric": path, "x": reference, "y": scheme, "borrowed": borrowed,
                             **compare(groups[reference, setting], results, path)})
    return rows


def runs_under(groups: dict, scheme: str, setting: str) -> tuple[list[dict] | None, bool]:
    """The scheme's runs under ``setting``, or its default runs where its graph reads none of
    the setting's keys; the flag says the runs are borrowed from the default."""
    if (scheme, setting) in groups:
        return groups[scheme, setting], False
    keys = [kv.partition("=")[0] for kv in setting.split(", ")] if setting else []
    ignored = IGNORED_BY_GRAPH.get(SCHEMES.get(scheme, ("", "", ""))[2], ())
    if keys and all(k in ignored for k in keys) and (scheme, "") in groups:
        return groups[scheme, ""], True
    return None, False


def verdict(p: float, low: float, high: float, wins: int, losses: int, runs_per_task: int) -> str:
    """The label of a claim ``a > b`` from P(a > b), its two-level interval, the scenario seeds
    that a won and lost (per-scenario P above or below 0.5) and the fewest runs per scenario
    either side has: *holds* / *reversed* only when the interval excludes 0.5, *split* for
    a mix of won and lost scenarios, *unclear* otherwise, *n/a* with one run per scenario
    (a scenario's P is then 0 or 1: no run-to-run spread can be seen)."""
    if runs_per_task < 2 or math.isnan(p):
        return "n/a"
    if low > 0.5:
        return "holds"
    if high < 0.5:
        return "reversed"
    return "split" if wins and losses else "unclear"


def compare(x_results: list[dict], y_results: list[dict], path: str) -> dict:
    """P(x > y) on ``path`` with its two-level interval, the shared scenario seeds and the
    seeds x won and lost, the verdict, and the smallest gap this design detects (``power``)."""
    xa, xb = by_task(x_results, path), by_task(y_results, path)
    p, low, high, tasks, reps = improvement_with_replicates(xa, xb, reps=FIRST_REPS, tolerance=FRACTION_TOLERANCE)
    per_task = per_task_improvement(xa, xb)
    wins, losses = sum(v > 0.5 for v in per_task.values()), sum(v < 0.5 for v in per_task.values())
    shared = set(per_task)
    fewest = min([len(xa[t]) for t in shared] + [len(xb[t]) for t in shared], default=0)
    gap, relative = detectable_gap(xa, xb)
    return {"p": p, "ci_low": low, "ci_high": high, "tasks": tasks, "wins": wins, "losses": losses,
            "runs_per_task": fewest, "verdict": verdict(p, low, high, wins, losses, fewest), "replicates": reps,
            "detectable": gap, "detectable_fraction": relative}


def power_note(r: dict) -> str:
    """The verdict as the design allows it to be read: a *split* or *unclear* one is no
    verdict at this design, beside the smallest gap it would have found (80 % power)."""
    text = r["verdict"]
    if text.startswith(("split", "unclear")):
        text += ": no verdict at this design"
    return text


def _detectable(r: dict) -> str:
    if math.isnan(r.get("detectable", math.nan)):
        return "—"
    return f"{_fmt(r['detectable'])} ({r['detectable_fraction']:.0%})"


def claim_rows(runs: RunSet, path: str = HEADLINE) -> list[dict]:
    """Each of the paper's pairwise conclusions under each setting, with its verdict."""
    groups = grouped(runs)
    settings = sorted({s for _, s in groups})
    rows = []
    for setting in settings:
        for a, b in PAPER_CLAIMS:
            (ra, borrowed_a), (rb, borrowed_b) = runs_under(groups, a, setting), runs_under(groups, b, setting)
            if ra is None or rb is None:
                continue
            row = compare(ra, rb, path)
            borrowed = [paper_name(x) for x, flag in ((a, borrowed_a), (b, borrowed_b)) if flag]
            if borrowed:
                row["verdict"] += f" ({', '.join(borrowed)}: the default runs; its graph reads no {setting.partition('=')[0]})"
            rows.append({"setting": setting, "claim": f"{paper_name(a)} > {paper_name(b)}", **row})
    return rows


GAP_WORTH = 1.05  # the tracker must beat static_best by 5 % for "gap closed" to be shown
YARDSTICKS = ("static_best", "static_best_hold", "tracker", "oracle")


def without_algo_keys(setting: str) -> str:
    """A setting less the algorithm's own keys (``algo.*``), which no yardstick reads: the
    setting whose yardsticks a scheme is judged against."""
    return ", ".join(kv for kv in setting.split(", ") if kv and not kv.startswith("algo.")) if setting else ""


def yardstick_rows(rows: list[dict], path: str = HEADLINE) -> list[dict]:
    """Every scheme of a setting that has ``static_best`` as a fraction of it and of the
    ``tracker`` (IQMs of ``path``), and the share of the gap from static_best to the
    tracker that it closes (1 = as good as the tracker, < 0 = below static_best). A
    learner's own settings (``algo.*``) do not separate it from the yardsticks."""
    iqm = {(r["scheme"], r["setting"]): r for r in rows if r["metric"] == path}
    final = {(r["scheme"], r["setting"]): r for r in rows if r["metric"] == "final.total_mbps"}
    out = []
    for base in sorted({without_algo_keys(s) for _, s in iqm}):
        if ("static_best", base) not in iqm:
            continue
        sb = iqm["static_best", base]["iqm"]
        tr = iqm["tracker", base]["iqm"] if ("tracker", base) in iqm else math.nan
        members = [g for g in iqm if without_algo_keys(g[1]) == base]
        for scheme, setting in sorted(members, key=lambda g: (_sort_key((g[0], "")), g[1])):
            r = iqm[scheme, setting]
            out.append({"setting": setting, "scheme": scheme, "runs": r["runs"], "tasks": r["tasks"], "time_avg": r,
                        "final": final.get((scheme, setting)), "of_static_best": r["iqm"] / sb, "of_tracker": r["iqm"] / tr,
                        # static users: the tracker only matches static_best (measured: 2.5 % ahead over ten
                        # scenario seeds, by flying there sooner), and so small a gap is no yardstick
                        "gap_closed": (r["iqm"] - sb) / (tr - sb) if tr > GAP_WORTH * sb else math.nan})
    return out


def _ci(r: dict | None, key: str = "iqm") -> str:
    """``value [low, high]``; a value without an interval (a single run) says so."""
    if not r:
        return ""
    if math.isnan(r["ci_low"]):
        return f"{_fmt(r[key])} (no interval)"
    return f"{_fmt(r[key])} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"


def _interval(r: dict) -> str:
    """A probability's interval, or n/a where the verdict has none."""
    return "n/a" if r["verdict"].startswith("n/a") or math.isnan(r["ci_low"]) else f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}]"


def to_csv(rows: list[dict]) -> str:
    cols = ["scheme", "name", "setting", "metric", "runs", "tasks", "iqm", "ci_low", "ci_high", "mean", "std", "paper", "replicates"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        # a single run has no interval: its bounds are empty, never NaN or a zero-width pair
        w.writerow({k: ("" if isinstance(r[k], float) and math.isnan(r[k]) else f"{r[k]:.6g}" if isinstance(r[k], float) else r[k])
                    for k in cols})
    return buf.getvalue()


def _fmt(x: float) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else (f"{x:.3g}" if abs(x) < 1 else f"{x:.2f}")


MD_COLUMNS = [
    ("time_avg.total_mbps", "total, time-avg [Mbps]"), ("time_avg.priority_mbps", "priority, time-avg [Mbps]"),
    ("final.total_mbps", "total, final [Mbps]"), ("final.priority_mbps", "priority, final [Mbps]"),
    ("time_avg.median_rate_priority_mbps", "median rate, priority [Mbps]"), ("time_avg.median_rate_normal_mbps", "median rate, normal [Mbps]"),
    ("time_avg.rate_p5_mbps", "5 % rate [Mbps]"), ("time_avg.outage_fraction", "outage"), ("time_avg.jain", "Jain"),
    ("train_seconds", "training [s]"), ("env_steps_per_second", "env-steps/s"),
]


def markdown(runs: RunSet, rows: list[dict] | None = None) -> str:
    """results.md: per setting, one line per scheme (IQM [95 % CI], paper's value), then the
    probability of improvement of RA-QAGC, the paper's claims, and the jobs that did not finish."""
    rows = summary_rows(runs) if rows is None else rows
    cell = {(r["scheme"], r["setting"], r["metric"]): r for r in rows}
    out = ["# Comparison", "",
           "IQM over runs (whole runs trimmed: int(n / 4) from each end, as rliable computes it) with its 95 % "
           "two-level bootstrap interval (scenario seeds drawn with replacement, then runs within each; Hesterberg's "
           "expanded percentile for few scenarios), so an interval speaks for the scenario distribution, not the seeds at "
           "hand; *paper* is the value the paper reports, shown only on the paper's own setting. "
           f"{_replicates_note(rows)}", "", f"{len(runs.finished)} finished jobs, {len(runs.unfinished)} not used (failed, missing, stale or invalid: listed at "
           f"the end). By category: {runs.summary()} (a job is its setting hash and its two seeds).", "", *[f"- {n}" for n in placement_notes(runs)],
           *([""] if placement_notes(runs) else [])]
    settings = sorted({r["setting"] for r in rows})
    if len(settings) > 1:  # a sweep: every setting on one line per scheme first
        out += ["## Every setting at a glance", "", "| setting | scheme | runs | total, time-avg | priority, time-avg | total, final |", "|---|---|---|---|---|---|"]
        for (scheme, setting) in sorted({(r["scheme"], r["setting"]) for r in rows}, key=lambda g: _sort_key(g)):
            cells = [cell.get((scheme, setting, m)) for m in ("time_avg.total_mbps", "time_avg.priority_mbps", "final.total_mbps")]
            text = [_ci(c) for c in cells]
            runs_ = cells[0]["runs"] if cells[0] else ""
            out.append(f"| {setting or 'default'} | {paper_name(scheme)} | {runs_} | " + " | ".join(text) + " |")
        out.append("")
    for setting in settings:
        out += [f"## {setting or 'default settings'}", ""]
        head = ["scheme", "runs"] + [label for _, label in MD_COLUMNS]
        out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        schemes = sorted({r["scheme"] for r in rows if r["setting"] == setting}, key=lambda s: _sort_key((s, "")))
        for s in schemes:
            line = [paper_name(s), str(cell.get((s, setting, HEADLINE), {}).get("runs", ""))]
            for path, _ in MD_COLUMNS:
                r = cell.get((s, setting, path))
                if r is None:
                    line.append("")
                    continue
                text = _ci(r)
                if r["paper"] != "" and path.startswith("time_avg"):
                    text += f" (paper {r['paper']})"
                line.append(text)
            out.append("| " + " | ".join(line) + " |")
        out.append("")
    against = yardstick_rows(rows)
    if against:
        out += ["## Against the yardsticks", "",
                "Every scheme beside the ones that need no learning (`static_best`: the best single deployment for the whole "
                "cycle, flown to from the fixed starts; `tracker`: a planner that knows the users ahead; `oracle`: the best "
                "deployment of every slot, no hop limit). Fractions are of the IQMs of the time-averaged total; *gap closed* "
                "= (scheme - static_best) / (tracker - static_best), where the tracker beats static_best by over 5 %.", "",
                "| setting | scheme | runs | total, time-avg | total, final | of static_best | of tracker | gap closed |", "|---|---|---|---|---|---|---|---|"]
        for r in against:
            out.append(f"| {r['setting'] or 'default'} | {paper_name(r['scheme'])} | {r['runs']} | {_ci(r['time_avg'])} | {_ci(r['final'])} | "
                       f"{_fmt(r['of_static_best'])} | {_fmt(r['of_tracker'])} | {_fmt(r['gap_closed'])} |")
        out.append("")
    poi = improvement_rows(runs)
    if poi:
        out += ["## Probability of improvement of RA-QAGC", "",
                "P(RA-QAGC > scheme) on a random pair of runs of one scenario seed, averaged over the scenario seeds both ran, "
                "with its 95 % two-level bootstrap interval; *won* = the shared scenario seeds on which RA-QAGC's P > 0.5.", "",
                "| setting | scheme | metric | P(RA-QAGC > scheme) | 95 % CI | won | verdict | detectable gap |", "|---|---|---|---|---|---|---|---|"]
        for r in poi:
            name = paper_name(r["y"]) + (" (default runs)" if r["borrowed"] else "")
            out.append(f"| {r['setting'] or 'default'} | {name} | {r['metric']} | {r['p']:.2f} | {_interval(r)} | "
                       f"{r['wins']} of {r['tasks']} | {power_note(r)} | {_detectable(r)} |")
        out.append("")
    claims = claim_rows(runs)
    if claims:
        out += ["## The paper's conclusions under each setting", "",
                f"On {HEADLINE}: *holds* when the two-level interval of P(a > b) lies above 0.5, *reversed* when below; "
                "else *split* when a won some scenario seeds and lost others, *unclear* when it did neither; *n/a* when a side "
                "has one run per scenario seed (no run-to-run spread, no interval). *a won* = the shared scenario seeds on "
                "which a's P > 0.5, of all the seeds both ran. *detectable gap*: the smallest difference of means (and its share "
                "of their mean) this design (its scenario seeds, runs and measured spread of the per-scenario gaps) finds with "
                "80 % power (`rl_uav.reporting.power`); a *split* or *unclear* verdict is no verdict at this design, not the "
                "absence of an effect.", "",
                "| setting | claim | P(a > b) | 95 % CI | a won | verdict | detectable gap |", "|---|---|---|---|---|---|---|"]
        for r in claims:
            out.append(f"| {r['setting'] or 'default'} | {r['claim']} | {r['p']:.2f} | {_interval(r)} | {r['wins']} of {r['tasks']} | "
                       f"{power_note(r)} | {_detectable(r)} |")
        out.append("")
    if runs.unfinished:
        out += ["## Jobs not used", "",
                "*failed*: a job folder without results.json (the job failed, was killed, or is still running); "
                "*missing*: asked for by the sweep and never started; *stale*: its results.json is of another configuration "
                "than the job's own (an older run whose rerun did not finish); *invalid*: its record cannot be used (a NaN, "
                "infinity, null or non-number metric, seeds that disagree with its config, no config to check it against, "
                "or records of one job that disagree). None of them is in any table above.", "",
                "| status | scheme | overrides | why |", "|---|---|---|---|"]
        for j in runs.unfinished:
            out.append(f"| {j.status} | {j.scheme} | `{' '.join(j.overrides)}` | {j.error.replace('|', '/')} |")
        out.append("")
    twice = [j for j in runs.jobs if j.duplicates]
    if twice:
        out += ["## Jobs with more than one record", "",
                "Records of one job (its setting hash and seeds) in several folders or archives: counted once, as the first.", "",
                "| scheme | overrides | records |", "|---|---|---|"]
        for j in twice:
            out.append(f"| {j.scheme} | `{' '.join(j.overrides)}` | {1 + len(j.duplicates)} |")
        out.append("")
    return "\n".join(out)


def _replicates_note(rows: list[dict]) -> str:
    """How many bootstrap replicates the intervals took (each until its bounds' Monte Carlo error was small)."""
    reps = [r["replicates"] for r in rows if r.get("replicates")]
    if not reps:
        return "No interval (single runs)."
    span = f"{min(reps):,}" if min(reps) == max(reps) else f"{min(reps):,} to {max(reps):,}"
    capped = " (some at the cap: their bounds may move by more)" if max(reps) >= MAX_REPS else ""
    return (f"Bootstrap replicates per interval: {span}{capped}, as many as hold each bound's Monte Carlo standard error "
            f"to a quarter of {MBPS_TOLERANCE} Mbps (of {FRACTION_TOLERANCE} for fractions; of {RELATIVE_TOLERANCE:.1%} "
            "of the value otherwise), so another bootstrap seed moves no printed bound by more than that.")
