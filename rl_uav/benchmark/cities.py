"""The benchmark's city tasks (suite v2's ``city`` and ``city_mobile``), from a leaderboard's runs:
the model-mismatch table (each planner with the textbook sigmoid against the same planner given
the city) and the learners against the causal trackers (the docs' ``city-tasks`` region), and
what a learner's model-based feature is worth with and without a city (``feature-worth``)."""

from __future__ import annotations

from rl_uav.benchmark import scorecard
from rl_uav.benchmark.score import CAUSAL, CITY_MAP, REFERENCES, scheme_id, utilities_by_pair, utility_ratio


#: the planners of the mismatch table: each with the textbook sigmoid and given the city (``+city_map``)
TASK_PLANNERS = ("static_best", "static_best_hold", "tracker_hold", "tracker_velocity", "tracker", "oracle")
#: (a learner, the same learner without its gain-table features): the feature-worth pairs
FEATURE_PAIRS = (("vdn", "vdn_blind"),)


def city_task_tables(runs: list[dict], tasks: list[dict]) -> str:
    """Two tables over the city tasks of ``tasks`` (the scorecard's task rows; a city task's unit
    is ``static_best+city_map``): the model-mismatch table (each planner's utility with the
    textbook model over the same planner's given the city, per task) and the learners against
    the causal trackers (the ratio of utilities per seed pair, IQM with its two-level interval)."""
    city = [t for t in tasks if t.get("unit", "").endswith(CITY_MAP)]
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    runs = [r for r in runs if r["task_hash"] in {t["hash"] for t in city}]
    card = scorecard.build(runs, city, runs[0]["suite"] if runs else "", focus=None) if runs else {"rows": {}}
    lines = ["Planning with the textbook model vs given the city, on the task's reference graph, same seeds: "
             "U(textbook) / U(given the city) per seed pair, IQM [two-level 95% interval] (pairs); "
             "score: the planner's IQM normalised score with the textbook model / given the city.", "",
             "| task | planner | U ratio | score, textbook | score, given the city |", "|---|---|---|---|---|"]
    for t in city:
        for p in TASK_PLANNERS:
            cell, _ = utility_ratio(utilities_by_pair(runs, t["name"], p, ref), utilities_by_pair(runs, t["name"], f"{p}{CITY_MAP}", ref))
            if cell == "-":
                continue
            sc = [card["rows"].get(name, {}).get("tasks", {}).get(t["name"]) for name in (p, f"{p}{CITY_MAP}")]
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
                text, low = utility_ratio(utilities_by_pair(runs, t["name"], s, ref), utilities_by_pair(runs, t["name"], c, ref))
                cells.append(f"**{text}**" if low > 1 else text)
            sc = card["rows"].get(s, {}).get("tasks", {}).get(t["name"])
            score = f"{sc['iqm']:.2f}" if sc else "-"
            lines.append(f"| {t['name']} | {scorecard.label(s)} | {score} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def feature_worth_table(runs: list[dict], tasks: list[dict]) -> str:
    """Each learner of ``FEATURE_PAIRS`` against itself without the gain-table features, on every
    task where both ran: U(with) / U(without) per seed pair, IQM with its two-level interval,
    and both rows' IQM scores. Off a city the gain table is exact; in one it is the textbook
    model's, so the pair says what the model-based feature is worth there."""
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    card = scorecard.build(runs, tasks, runs[0].get("suite", "") if runs else "", focus=None) if runs else {"rows": {}}
    lines = ["Each learner with its mean-channel gain features (the gain table: exact without a city, the textbook "
             "sigmoid's in one) against the same learner without them: U(with) / U(without) per seed pair, IQM "
             "[two-level 95% interval] (pairs), and each row's IQM normalised score.", "",
             "| task | learner | channel of the task | U ratio, with / without | score, with | score, without |",
             "|---|---|---|---|---|---|"]
    for with_, without in FEATURE_PAIRS:
        for t in tasks:
            cell, _ = utility_ratio(utilities_by_pair(runs, t["name"], with_, ref), utilities_by_pair(runs, t["name"], without, ref))
            if cell == "-":
                continue
            sc = [card["rows"].get(name, {}).get("tasks", {}).get(t["name"]) for name in (with_, without)]
            channel = "a city (the gains the textbook's)" if t.get("unit", "").endswith(CITY_MAP) else "the textbook model (the gains exact)"
            lines.append(f"| {t['name']} | {scorecard.label(with_)} | {channel} | {cell} | "
                         + " | ".join(f"{c['iqm']:.2f} ({c['n']})" if c else "-" for c in sc) + " |")
    return "\n".join(lines) + "\n"
