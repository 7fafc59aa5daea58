"""The comparison's tables, made from saved jobs (``runs.RunSet``), never from live objects.

One row per group and metric: a group is a scheme plus every swept setting that is not
a seed (so two channel models are never averaged into one row); runs are stratified by
scenario seed for the intervals (``stats``).
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict

import numpy as np

from rl_uav.reporting.runs import RunSet
from rl_uav.reporting.stats import iqm_interval, probability_of_improvement

# scheme id (conf/experiment/<id>.yaml) -> (the paper's row name, algo, graph name)
SCHEMES = {
    "ra_qagc": ("RA-QAGC", "iql", "ra_qagc"),
    "gc_kmeans": ("GC-km", "iql", "kmeans"),
    "kmeans": ("K-means", "static", "kmeans_static"),
    "gc_snrp": ("GC-SNRP", "iql", "snr"),
    "igcvis": ("iGCVis (GVis&Comm)", "gnn_ac", "grid"),
    "random": ("Random", "static", "random"),
    "jutap": ("JUTAP", "dqn", "grid"),
    "optimal": ("extra: optimal static", "static", "optimal"),
    "static_ra_qagc": ("extra: static RA-QAGC", "static", "ra_qagc"),
    "iql_grid": ("extra: IQL on grid", "iql", "grid"),
    "igcvis_ra_qagc": ("extra: iGCVis on RA-QAGC", "gnn_ac", "ra_qagc"),
    # yardsticks that need no learning (rl_uav.planners), on the RA-QAGC graph by default
    "static_best": ("extra: static_best", "static_best", "ra_qagc"),
    "static_best_hold": ("extra: static_best held from slot 0", "static_best", "ra_qagc"),
    "tracker": ("extra: tracker", "tracker", "ra_qagc"),
    "oracle": ("extra: oracle", "oracle", "ra_qagc"),
}
ORDER = list(SCHEMES)

# the paper's reported numbers (Section V), shown beside ours, never tuned to; the
# paper does not say whether they are final-slot or time-averaged, so both rows get them
PAPER = {
    "ra_qagc": {"total_mbps": 59.4, "priority_mbps": 23.9, "median_rate_priority_mbps": 0.85, "median_rate_normal_mbps": 0.55},
    "gc_kmeans": {"total_mbps": 51.7, "priority_mbps": 17.9},
    "kmeans": {"total_mbps": 45.2, "priority_mbps": 15.4},
    "gc_snrp": {"total_mbps": 37.8, "priority_mbps": 12.6},
    "igcvis": {"total_mbps": 36.7, "priority_mbps": 11.6},
    "random": {"total_mbps": 33.9, "priority_mbps": 9.7},
    "jutap": {"total_mbps": 28.2, "priority_mbps": 8.4},
}

# the paper's pairwise conclusions (Section V): scheme a beats scheme b
PAPER_CLAIMS = [("ra_qagc", "gc_kmeans"), ("gc_kmeans", "kmeans"), ("kmeans", "gc_snrp"), ("gc_snrp", "random"),
                ("ra_qagc", "igcvis"), ("ra_qagc", "jutap")]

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
    if scheme in SCHEMES:
        return SCHEMES[scheme][0]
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
    for p in path.split("."):
        value = value[p]
    return float(value)


def paper_value(scheme: str, path: str):
    key = path.partition(".")[2] or path
    return PAPER.get(scheme, {}).get(key, "")


def _sort_key(group):
    scheme, setting = group
    return (setting, ORDER.index(scheme) if scheme in ORDER else len(ORDER), scheme)


def grouped(runs: RunSet) -> dict[tuple[str, str], list[dict]]:
    """(scheme, setting) -> the finished jobs' results, in the report's order."""
    swept = runs.swept_keys()
    groups = defaultdict(list)
    for job in runs.finished:
        groups[runs.group_of(job, swept)].append(job.results)
    return dict(sorted(groups.items(), key=lambda kv: _sort_key(kv[0])))


def by_task(results: list[dict], path: str) -> dict[int, list[float]]:
    """Scenario seed (the stratum) -> the runs' values of ``path``."""
    tasks = defaultdict(list)
    for r in results:
        v = metric(r, path)
        if not math.isnan(v):
            tasks[int(r.get("scenario_seed", 0))].append(v)
    return dict(tasks)


def summary_rows(runs: RunSet, metrics=METRICS) -> list[dict]:
    """One row per group and metric: IQM and its 95 % stratified-bootstrap interval."""
    rows = []
    for (scheme, setting), results in grouped(runs).items():
        for path in metrics:
            tasks = by_task(results, path)
            if not tasks:
                continue
            values = np.concatenate([np.asarray(v) for v in tasks.values()])
            point, low, high = iqm_interval(list(tasks.values()))
            rows.append({
                "scheme": scheme, "name": paper_name(scheme), "setting": setting, "metric": path,
                "runs": len(values), "tasks": len(tasks), "iqm": float(point), "ci_low": float(low), "ci_high": float(high),
                "mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                "paper": paper_value(scheme, path),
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
                p, low, high, tasks = probability_of_improvement(by_task(groups[reference, setting], path), by_task(results, path))
                rows.append({"setting": setting, "metric": path, "x": reference, "y": scheme, "p": p, "ci_low": low, "ci_high": high,
                             "tasks": tasks, "borrowed": borrowed})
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


def claim_rows(runs: RunSet, path: str = HEADLINE) -> list[dict]:
    """Each of the paper's pairwise conclusions under each setting: holds, reversed or unclear."""
    groups = grouped(runs)
    settings = sorted({s for _, s in groups})
    rows = []
    for setting in settings:
        for a, b in PAPER_CLAIMS:
            (ra, borrowed_a), (rb, borrowed_b) = runs_under(groups, a, setting), runs_under(groups, b, setting)
            if ra is None or rb is None:
                continue
            xa, xb = by_task(ra, path), by_task(rb, path)
            p, low, high, tasks = probability_of_improvement(xa, xb)
            few = min(min(len(v) for v in xa.values()), min(len(v) for v in xb.values())) < 2
            if few:  # one run per scenario: resampling within a scenario cannot spread, so no interval
                verdict = "leans holds (1 run per scenario)" if p > 0.5 else "leans reversed (1 run per scenario)" if p < 0.5 else "tie"
            else:
                verdict = "holds" if low > 0.5 else "reversed" if high < 0.5 else "unclear"
            borrowed = [paper_name(x) for x, flag in ((a, borrowed_a), (b, borrowed_b)) if flag]
            if borrowed:
                verdict += f" ({', '.join(borrowed)}: the default runs; its graph reads no {setting.partition('=')[0]})"
            rows.append({"setting": setting, "claim": f"{paper_name(a)} > {paper_name(b)}", "p": p, "ci_low": low, "ci_high": high,
                         "tasks": tasks, "verdict": verdict})
    return rows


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
                        # static users: the tracker only matches static_best, and the gap is no yardstick
                        "gap_closed": (r["iqm"] - sb) / (tr - sb) if tr > 1.01 * sb else math.nan})
    return out


def _ci(r: dict | None) -> str:
    return f"{_fmt(r['iqm'])} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]" if r else ""


def to_csv(rows: list[dict]) -> str:
    cols = ["scheme", "name", "setting", "metric", "runs", "tasks", "iqm", "ci_low", "ci_high", "mean", "std", "paper"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in cols})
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
           "IQM over runs with its 95 % stratified-bootstrap interval (runs resampled within each scenario seed; "
           f"rliable's protocol); *paper* is the value the paper reports. {len(runs.finished)} finished jobs, "
           f"{len(runs.unfinished)} failed or missing.", ""]
    settings = sorted({r["setting"] for r in rows})
    if len(settings) > 1:  # a sweep: every setting on one line per scheme first
        out += ["## Every setting at a glance", "", "| setting | scheme | runs | total, time-avg | priority, time-avg | total, final |", "|---|---|---|---|---|---|"]
        for (scheme, setting) in sorted({(r["scheme"], r["setting"]) for r in rows}, key=lambda g: _sort_key(g)):
            cells = [cell.get((scheme, setting, m)) for m in ("time_avg.total_mbps", "time_avg.priority_mbps", "final.total_mbps")]
            text = [f"{_fmt(c['iqm'])} [{_fmt(c['ci_low'])}, {_fmt(c['ci_high'])}]" if c else "" for c in cells]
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
                text = f"{_fmt(r['iqm'])} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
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
                "= (scheme - static_best) / (tracker - static_best), where the tracker beats static_best by over 1 %.", "",
                "| setting | scheme | runs | total, time-avg | total, final | of static_best | of tracker | gap closed |", "|---|---|---|---|---|---|---|---|"]
        for r in against:
            out.append(f"| {r['setting'] or 'default'} | {paper_name(r['scheme'])} | {r['runs']} | {_ci(r['time_avg'])} | {_ci(r['final'])} | "
                       f"{_fmt(r['of_static_best'])} | {_fmt(r['of_tracker'])} | {_fmt(r['gap_closed'])} |")
        out.append("")
    poi = improvement_rows(runs)
    if poi:
        out += ["## Probability of improvement of RA-QAGC", "",
                "P(RA-QAGC > scheme) on a random pair of runs of one scenario seed, averaged over seeds, with its 95 % bootstrap interval.", "",
                "| setting | scheme | metric | P(RA-QAGC > scheme) | 95 % CI | scenario seeds |", "|---|---|---|---|---|---|"]
        for r in poi:
            name = paper_name(r["y"]) + (" (default runs)" if r["borrowed"] else "")
            out.append(f"| {r['setting'] or 'default'} | {name} | {r['metric']} | {r['p']:.2f} | [{r['ci_low']:.2f}, {r['ci_high']:.2f}] | {r['tasks']} |")
        out.append("")
    claims = claim_rows(runs)
    if claims:
        out += ["## The paper's conclusions under each setting", "",
                f"On {HEADLINE}: *holds* when the interval of P(a > b) lies above 0.5, *reversed* when below, else *unclear*; "
                "with one run per scenario the interval says nothing, so only the side of 0.5 is given (*leans*).", "",
                "| setting | claim | P(a > b) | 95 % CI | verdict |", "|---|---|---|---|---|"]
        for r in claims:
            out.append(f"| {r['setting'] or 'default'} | {r['claim']} | {r['p']:.2f} | [{r['ci_low']:.2f}, {r['ci_high']:.2f}] | {r['verdict']} |")
        out.append("")
    if runs.unfinished:
        out += ["## Jobs that did not finish", "",
                "*failed*: a job folder without results.json (the job failed, was killed, or is still running); "
                "*missing*: asked for by the sweep and never started. The last line of the job's log is shown.", "",
                "| status | scheme | overrides | why |", "|---|---|---|---|"]
        for j in runs.unfinished:
            out.append(f"| {j.status} | {j.scheme} | `{' '.join(j.overrides)}` | {j.error.replace('|', '/')} |")
        out.append("")
    return "\n".join(out)
