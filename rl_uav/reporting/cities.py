"""The tables of the city studies, from their committed records (``experiments/results/city_los/``
and ``city_mismatch/records.json``): shared by the study scripts and the docs' generated regions."""

from __future__ import annotations

import statistics

MISMATCH_PLANNERS = ("static_best", "tracker", "oracle")  # the mismatch study's planners, in its order
CHANNEL_MODELS = ("textbook", "city")


def los_table(records: dict) -> str:
    """The Markdown table of the records: per environment and bin, the city's LoS fraction,
    the sigmoid's, their difference, and whether it is within the tolerance."""
    envs = records["environments"]
    lines = [
        f"LoS fraction per elevation bin: {records['cities']} cities per environment, "
        f"{records['links']} links per city and bin, UAV at {records['altitude_m']:g} m, users in the streets "
        f"(city / sigmoid / difference; `*` outside +-{records['tolerance']:g}).",
        "",
        "| elevation [deg] | " + " | ".join(e["environment"] for e in envs) + " |",
        "|---|" + "---|" * len(envs),
    ]
    for i, (lo, hi) in enumerate(envs[0]["bins_deg"]):
        cells = []
        for e in envs:
            frac = e["los_links"][i] / e["links_per_bin"]
            diff = frac - e["sigmoid_mean"][i]
            flag = "*" if abs(diff) > records["tolerance"] else ""
            cells.append(f"{frac:.3f} / {e['sigmoid_mean'][i]:.3f} / {diff:+.3f}{flag}")
        lines.append(f"| {lo:g}-{hi:g} | " + " | ".join(cells) + " |")
    within = [sum(abs(e["los_links"][i] / e["links_per_bin"] - e["sigmoid_mean"][i]) <= records["tolerance"]
                  for i in range(len(e["bins_deg"]))) for e in envs]
    worst = [max(abs(e["los_links"][i] / e["links_per_bin"] - e["sigmoid_mean"][i]) for i in range(len(e["bins_deg"]))) for e in envs]
    lines.append("| bins within tolerance | " + " | ".join(f"{w} of {len(envs[0]['bins_deg'])}" for w in within) + " |")
    lines.append("| largest difference | " + " | ".join(f"{w:.3f}" for w in worst) + " |")
    return "\n".join(lines) + "\n"


def mismatch_table(records: dict) -> str:
    """Per setting and planner: the utility planned with the model and with the city (mean over
    scenario seeds), and the ratio model / city (mean, min, max over the seeds)."""
    rows = records["rows"]
    lines = [
        f"Time-averaged weighted utility [Mbps] on the true city, graph {records['graph']}, "
        f"{records['eval']['fading_draws']} fading draws x {records['eval']['starts']} starts: planned with the textbook "
        "sigmoid vs with the city; ratio = textbook / city (mean [min, max] over seeds).",
        "",
        "| setting | planner | scenario seeds | textbook | city | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for setting in records["settings"]:
        for planner in MISMATCH_PLANNERS:
            by = {m: {r["scenario_seed"]: r["utility"] for r in rows if r["setting"] == setting and r["planner"] == planner
                      and r["channel_model"] == m} for m in CHANNEL_MODELS}
            seeds = sorted(set(by["textbook"]) & set(by["city"]))
            if not seeds:
                continue
            ratios = [by["textbook"][s] / by["city"][s] for s in seeds]
            lines.append(f"| {setting} | {planner} | {', '.join(map(str, seeds))} | {statistics.mean(by['textbook'][s] for s in seeds):.2f} | "
                         f"{statistics.mean(by['city'][s] for s in seeds):.2f} | "
                         f"{statistics.mean(ratios):.3f} [{min(ratios):.3f}, {max(ratios):.3f}] |")
    return "\n".join(lines) + "\n"


# ---- the city tasks of the benchmark (suite v2), from the committed leaderboard's runs ----------

#: the planners of the mismatch table: each with the textbook sigmoid and given the city (``+city_map``)
TASK_PLANNERS = ("static_best", "static_best_hold", "tracker_hold", "tracker_velocity", "tracker", "oracle")
#: what every learner is compared to first: the causal trackers a practitioner without a city map has
CAUSAL = ("tracker_hold", "tracker_velocity")


def _utilities(runs: list[dict], task: str, row: str, ref: dict) -> dict:
    from rl_uav.benchmark.score import scheme_id

    return {(r["scenario_seed"], r["seed"]): r["utility"] for r in runs if r["task"] == task and scheme_id(r, ref) == row}


def _ratio_cell(num: dict, den: dict) -> tuple[str, float]:
    """The IQM of U_num / U_den over the seed pairs both ran, with its two-level interval
    (strata: scenario seeds), as ``IQM [low, high] (n)``; and the interval's low end."""
    from rl_uav.reporting.stats import iqm_interval

    pairs = sorted(set(num) & set(den))
    if not pairs:
        return "-", float("nan")
    by: dict = {}
    for s, seed in pairs:
        by.setdefault(s, []).append(num[(s, seed)] / den[(s, seed)])
    point, low, high = iqm_interval([by[s] for s in sorted(by)])
    return f"{float(point):.3f} [{float(low):.3f}, {float(high):.3f}] ({len(pairs)})", float(low)


def city_task_tables(runs: list[dict], tasks: list[dict]) -> str:
    """Two tables over the city tasks of ``tasks`` (the scorecard's task rows; a city task's unit
    is ``static_best+city_map``): the model-mismatch table (each planner's utility with the
    textbook model over the same planner's given the city, per task) and the learners against
    the causal trackers (the ratio of utilities per seed pair, IQM with its two-level interval)."""
    from rl_uav.benchmark import scorecard
    from rl_uav.benchmark.score import REFERENCES, scheme_id

    city = [t for t in tasks if t.get("unit", "").endswith("+city_map")]
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    runs = [r for r in runs if r["task_hash"] in {t["hash"] for t in city}]
    card = scorecard.build(runs, city, runs[0]["suite"] if runs else "", focus=None) if runs else {"rows": {}}
    lines = ["Planning with the textbook model vs given the city, on the task's reference graph, same seeds: "
             "U(textbook) / U(given the city) per seed pair, IQM [two-level 95% interval] (pairs); "
             "score: the planner's IQM normalised score with the textbook model / given the city.", "",
             "| task | planner | U ratio | score, textbook | score, given the city |", "|---|---|---|---|---|"]
    for t in city:
        for p in TASK_PLANNERS:
            cell, _ = _ratio_cell(_utilities(runs, t["name"], p, ref), _utilities(runs, t["name"], f"{p}+city_map", ref))
            if cell == "-":
                continue
            sc = [card["rows"].get(name, {}).get("tasks", {}).get(t["name"]) for name in (p, f"{p}+city_map")]
            lines.append(f"| {t['name']} | `{p}` | {cell} | "
                         + " | ".join(f"{c['iqm']:.2f}" if c else "-" for c in sc) + " |")
    lines += ["", "The learners (every row that is no reference line) against the causal trackers with the textbook model: "
              "U(learner) / U(tracker) per seed pair, IQM [two-level 95% interval] (pairs); **bold**: the interval's "
              "low end above 1.", "",
              "| task | learner | score | / tracker (causal, hold) | / tracker (causal, velocity) |", "|---|---|---|---|---|"]
    for t in city:
        learners = sorted({scheme_id(r, ref) for r in runs if r["task"] == t["name"]} - set(REFERENCES),
                          key=lambda s: -card["rows"][s]["tasks"][t["name"]]["iqm"] if t["name"] in card["rows"].get(s, {}).get("tasks", {}) else 0)
        for s in learners:
            cells = []
            for c in CAUSAL:
                text, low = _ratio_cell(_utilities(runs, t["name"], s, ref), _utilities(runs, t["name"], c, ref))
                cells.append(f"**{text}**" if low > 1 else text)
            sc = card["rows"].get(s, {}).get("tasks", {}).get(t["name"])
            score = f"{sc['iqm']:.2f}" if sc else "-"
            lines.append(f"| {t['name']} | {scorecard.label(s)} | {score} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
