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

