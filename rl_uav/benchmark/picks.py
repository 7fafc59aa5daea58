"""Which learner to pick for which task, from a leaderboard's runs (the docs' ``learner-picks``
region): per task, the learners by IQM score, and the best one against the causal tracker
(the planner a practitioner could deploy instead of learning), as a ratio of utilities per
seed pair with its two-level interval."""

from __future__ import annotations

from rl_uav.benchmark import scorecard
from rl_uav.benchmark.score import CAUSAL, REFERENCES, scheme_id, utilities_by_pair, utility_ratio

#: the algorithms that learn nothing: the planners, the yardsticks and the static deployments
NOT_LEARNING = ("static", "static_best", "tracker", "oracle", "random_moves")


def learners(runs: list[dict], ref: dict) -> set[str]:
    """The rows whose runs trained a policy (any algorithm but the planners' and static ones)."""
    return {scheme_id(r, ref) for r in runs if r["algo"] not in NOT_LEARNING} - set(REFERENCES)


def picks_table(runs: list[dict], tasks: list[dict]) -> str:
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    card = scorecard.build(runs, tasks, runs[0].get("suite", "") if runs else "", focus=None) if runs else {"rows": {}}
    rows = card["rows"]
    lines = ["Per task: the learners by IQM normalised score (runs; *provisional*: fewer than the task asks), and "
             "the first (complete rows before provisional ones) against the better causal tracker (hold or velocity forecast, by IQM score): "
             "U(learner) / U(tracker) per seed pair, IQM [two-level 95% interval] (pairs); **bold**: the interval's low end above 1.",
             "", "| task | learners, best first | causal tracker | best learner / causal tracker |", "|---|---|---|---|"]
    for t in tasks:
        name = t["name"]

        def cell(s):
            return rows.get(s, {}).get("tasks", {}).get(name)

        # the complete rows first (a provisional row's few runs rank nothing), each part by score
        mine = sorted((s for s in learners(runs, ref) if cell(s)),
                      key=lambda s: (cell(s)["n"] < t["runs_expected"], -cell(s)["iqm"], s))
        if not mine:
            lines.append(f"| {name} | (no learner has run) | - | - |")
            continue
        ranked = ", ".join(f"{scorecard.label(s)} {cell(s)['iqm']:.2f} ({cell(s)['n']}{'' if cell(s)['n'] >= t['runs_expected'] else ', provisional'})"
                           for s in mine)
        causal = [c for c in CAUSAL if cell(c)]
        if not causal:
            lines.append(f"| {name} | {ranked} | - | - |")
            continue
        best_causal = max(causal, key=lambda c: cell(c)["iqm"])
        text, low = utility_ratio(utilities_by_pair(runs, name, mine[0], ref), utilities_by_pair(runs, name, best_causal, ref))
        lines.append(f"| {name} | {ranked} | {scorecard.label(best_causal)} {cell(best_causal)['iqm']:.2f} | "
                     f"{scorecard.label(mine[0])}: {f'**{text}**' if low > 1 else text} |")
    return "\n".join(lines) + "\n"
