"""Scorecards: the statistics of ``score`` per scheme, as JSON, Markdown, a figure and TensorBoard."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from rl_uav.benchmark import score
from rl_uav.benchmark.records import check_poolable
from rl_uav.reporting.schemes import SCHEMES

#: the suffix of a planner that plans on the true city (``rl_uav.experiment.training.scheme_of``)
CITY_MAP = "+city_map"

#: the reference lines' labels: what each knows (the unit knows the whole cycle's users)
REFERENCE_LABELS = {
    "random_moves": "reference: random legal moves (the score's 0)",
    "static_best": "reference: static_best, flown to (the score's 1 outside a city; knows the whole cycle's users)",
    "static_best_hold": "reference: static_best held from slot 0 (knows the whole cycle's users)",
    "oracle": "reference: oracle (best deployment every slot, no hop limit)",
    "tracker": "reference: tracker (clairvoyant)",
    "tracker_hold": "reference: tracker (causal, hold)",
    "tracker_velocity": "reference: tracker (causal, velocity)",
    # in a city the planners above plan with the textbook sigmoid; these plan on the true city
    "static_best+city_map": "reference: static_best given the city, flown to (a city's 1; knows the whole cycle's users)",
    "static_best_hold+city_map": "reference: static_best given the city, held from slot 0",
    "oracle+city_map": "reference: oracle given the city",
    "tracker+city_map": "reference: tracker (clairvoyant) given the city",
    "tracker_hold+city_map": "reference: tracker (causal, hold) given the city",
    "tracker_velocity+city_map": "reference: tracker (causal, velocity) given the city",
}
SMOKE = "smoke: not comparable"


#: the scheme prefix of BenchMARL's algorithms scored by rl_uav (``rl_uav.integrations.benchmarl``)
BENCHMARL = "benchmarl_"


def label(scheme: str) -> str:
    if scheme in REFERENCE_LABELS:
        return REFERENCE_LABELS[scheme]
    if scheme in SCHEMES:
        return SCHEMES[scheme][0].removeprefix("extra: ")
    if scheme.startswith(BENCHMARL) and "@" not in scheme:  # rl_uav.integrations.benchmarl's rows: benchmarl_<algo>[_<name>]
        algo, _, name = scheme.removeprefix(BENCHMARL).partition("_")
        return f"BenchMARL {algo.upper()} ({name or 'its default hyperparameters'})"
    return scheme


def applies(scheme: str, task: dict) -> bool:
    """Whether ``task`` asks for runs of ``scheme``: a planner given the true city exists only
    on a task with a city map (whose unit is planned on it), so outside a city it owes none."""
    return CITY_MAP not in scheme or CITY_MAP in task.get("unit", score.UNIT)


def build(records: list[dict], tasks: list[dict], version: str, smoke: bool = False, focus=None) -> dict:
    """The scorecard of every scheme in ``records`` on ``tasks`` (dicts: name, hash,
    reference_graph, runs_expected); ``focus``: the scheme (a list, or "*": every row) whose PoI
    over every other row is given (``improvement``: focus -> other -> PoI)."""
    hashes = {t["hash"] for t in tasks}
    records = [r for r in records if r["task_hash"] in hashes]
    check_poolable(records)
    ref = {t["hash"]: t["reference_graph"] for t in tasks}
    norms = score.normalisers(records, ref, {t["hash"]: t.get("unit", score.UNIT) for t in tasks})
    scored = score.scores(records, norms, ref)
    wall: dict = defaultdict(lambda: defaultdict(list))
    for r in records:
        wall[score.scheme_id(r, ref)][r["task"]].append(r["wall_seconds"])
    expected = {t["name"]: t["runs_expected"] for t in tasks}
    rows = {}
    for scheme, per_task in scored.items():
        cells = {t: {**score.task_iqm(per_task[t]), "expected": expected[t], "wall_seconds": float(np.mean(wall[scheme][t]))}
                 for t in expected if t in per_task}
        owed = {t["name"]: t["runs_expected"] for t in tasks if applies(scheme, t)}
        complete = all(t in cells and cells[t]["n"] >= n for t, n in owed.items())
        rows[scheme] = {"label": label(scheme), "reference": scheme in score.REFERENCES, "tasks": cells,
                        "aggregate": score.aggregate_iqm(per_task), "provisional": not complete,
                        "runs_expected": sum(owed.values()), "profile": score.profile(per_task).tolist()}
    order = sorted(rows, key=lambda s: (-rows[s]["aggregate"]["iqm"], s))
    card = {"suite": version, "smoke": smoke, "comparable": not smoke, "tasks": tasks, "order": order, "rows": rows,
            "taus": score.TAUS.tolist(), "unscored_runs": len(records) - sum(c["n"] for r in rows.values() for c in r["tasks"].values())}
    focus = order if focus == "*" else [focus] if isinstance(focus, str) else list(focus or [])
    card["improvement"] = {f: {other: score.improvement(scored[f], scored[other]) for other in order if other != f}
                           for f in focus if f in rows}
    return card


def _num(x: float) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def _ci(cell: dict) -> str:
    return f"{_num(cell['iqm'])} [{_num(cell['low'])}, {_num(cell['high'])}]"


def _n(cell: dict, expected: int) -> str:
    return f"{cell['n']}" if cell["n"] >= expected else f"{cell['n']}/{expected} provisional"


def leaderboard_table(card: dict) -> str:
    """One row per scheme: aggregate IQM score [interval], n, and the per-task IQMs."""
    names = [t["name"] for t in card["tasks"]]
    head = "| scheme | aggregate IQM [95% CI] | runs | " + " | ".join(names) + " |\n"
    head += "|---|---|---|" + "---|" * len(names) + "\n"
    lines = []
    for s in card["order"]:
        row = card["rows"][s]
        n = row["aggregate"]["n"]
        runs = f"{n}" if not row["provisional"] else f"{n}/{row['runs_expected']} provisional"
        per = [(_num(row["tasks"][t]["iqm"]) if t in row["tasks"] else "-") for t in names]
        lines.append(f"| {row['label']} | {_ci(row['aggregate'])} | {runs} | " + " | ".join(per) + " |")
    return head + "\n".join(lines) + "\n"


def scheme_markdown(card: dict, scheme: str) -> str:
    row = card["rows"][scheme]
    out = [f"# Scorecard: {row['label']} (suite {card['suite']})", ""]
    if card["smoke"]:
        out += [f"**{SMOKE}** (one seed pair, the smoke budget, the planners at their cheapest)", ""]
    out += ["s = (U - U_random_moves) / (U_unit - U_random_moves) per run, on the task's reference graph, same seeds; "
            "the unit is static_best, in a city static_best given the city.", "",
            "| task | task hash | IQM score [95% CI] | runs | wall s/run |", "|---|---|---|---|---|"]
    for t in card["tasks"]:
        cell = row["tasks"].get(t["name"])
        if cell is None and not applies(scheme, t):
            out.append(f"| {t['name']} | {t['hash']} | - | none asked (no city map) | - |")
        elif cell is None:
            out.append(f"| {t['name']} | {t['hash']} | - | 0/{t['runs_expected']} provisional | - |")
        else:
            out.append(f"| {t['name']} | {t['hash']} | {_ci(cell)} | {_n(cell, t['runs_expected'])} | {cell['wall_seconds']:.1f} |")
    agg = row["aggregate"]
    out += ["", f"Aggregate IQM over {agg['tasks']} task(s): **{_ci(agg)}** ({agg['n']} runs; stratified bootstrap)"
            + (" — provisional" if row["provisional"] else ""), ""]
    if card["improvement"].get(scheme):
        out += ["| P(this > entry) | 95% CI | tasks |", "|---|---|---|"]
        for other, p in card["improvement"][scheme].items():
            out.append(f"| over {card['rows'][other]['label']} | {_num(p['poi'])} [{_num(p['low'])}, {_num(p['high'])}] | {p['tasks']} |")
        out.append("")
    return "\n".join(out)


def to_json(card: dict) -> str:
    """Stable JSON (NaN written as null, so the file is valid JSON)."""

    def clean(o):
        if isinstance(o, float):
            return None if math.isnan(o) else round(o, 6)
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(card), indent=1, sort_keys=True) + "\n"


def profile_figure(card: dict, schemes: list[str] | None = None):
    """The performance profile (fraction of runs with s > tau, averaged over tasks) of ``schemes``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for s in schemes or card["order"]:
        row = card["rows"][s]
        ax.plot(card["taus"], row["profile"], ls="--" if row["reference"] else "-", label=row["label"][:60])
    ax.axvline(0, color="grey", lw=0.5)
    ax.axvline(1, color="grey", lw=0.5)
    ax.set_xlabel("normalised score tau (0: random legal moves, 1: static_best)")
    ax.set_ylabel("fraction of runs with s > tau")
    ax.set_title(f"Performance profile, suite {card['suite']}" + (f" ({SMOKE})" if card["smoke"] else ""))
    ax.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    return fig


def write(card: dict, out: Path, scheme: str) -> Path:
    """scorecard.json, scorecard.md, profile.png and a TensorBoard run (text and image) under ``out``."""
    from torch.utils.tensorboard import SummaryWriter

    out.mkdir(parents=True, exist_ok=True)
    (out / "scorecard.json").write_text(to_json(card))
    md = scheme_markdown(card, scheme)
    (out / "scorecard.md").write_text(md)
    fig = profile_figure(card)
    fig.savefig(out / "profile.png", dpi=120)
    with SummaryWriter(str(out / "tb")) as writer:
        writer.add_text("scorecard", md)
        writer.add_figure("performance_profile", fig)
    return out / "scorecard.md"
