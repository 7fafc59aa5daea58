"""Figures in the style of the paper, each a function of saved data (tensors, dicts).

Every function returns a matplotlib Figure; callers save it (PNG) and/or log it.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # figures are files, never windows
import matplotlib.pyplot as plt
import numpy as np


def deployment_map(users, priority, waypoints, neighbours, mask, deployment_xy=None, area_m=1000.0, title="Deployment"):
    """Fig. 2 style: users by tier, waypoints, hop edges, the chosen UAV positions."""
    users, priority = np.asarray(users), np.asarray(priority, dtype=bool)
    wp, nb, mk = np.asarray(waypoints), np.asarray(neighbours), np.asarray(mask, dtype=bool)
    fig, ax = plt.subplots(figsize=(6, 6))
    src = np.repeat(np.arange(len(wp)), nb.shape[1])[mk.reshape(-1)]
    dst = nb.reshape(-1)[mk.reshape(-1)]
    keep = src < dst  # each undirected edge once, no self-loops
    segs = np.stack([wp[src[keep]], wp[dst[keep]]], 1)
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(segs, colors="0.8", linewidths=0.4, zorder=1))
    ax.scatter(wp[:, 0], wp[:, 1], s=10, c="tab:blue", label=f"waypoints (M={len(wp)})", zorder=2)
    ax.scatter(users[~priority, 0], users[~priority, 1], s=14, c="tab:green", marker="o", label="normal users", zorder=3)
    ax.scatter(users[priority, 0], users[priority, 1], s=30, c="tab:red", marker="*", label="priority users", zorder=3)
    if deployment_xy is not None:
        d = np.asarray(deployment_xy)
        ax.scatter(d[:, 0], d[:, 1], s=160, c="k", marker="^", label="UAVs", zorder=4)
    ax.set(xlim=(0, area_m), ylim=(0, area_m), xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return fig


def rate_cdf(per_user_mbps, priority, title="Per-user rate CDF"):
    """Fig. 3 style: empirical CDF of per-user rates, one curve per tier."""
    r, p = np.asarray(per_user_mbps), np.asarray(priority, dtype=bool)
    fig, ax = plt.subplots(figsize=(6, 4))
    for mask, name, color in [(p, "priority", "tab:red"), (~p, "normal", "tab:green")]:
        x = np.sort(r[mask])
        if len(x):
            ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", color=color, label=f"{name} (median {np.median(x):.2f} Mbps)")
    ax.set(xlabel="rate [Mbps]", ylabel="CDF", title=title, ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def trajectories(users, priority, waypoints, paths_xy, area_m=1000.0, title="Learned trajectories"):
    """Fig. 6 style: each UAV's path over one episode (start o, end ^)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_paths(ax, users, priority, waypoints, paths_xy, area_m, title)
    fig.tight_layout()
    return fig


def _draw_paths(ax, users, priority, waypoints, paths_xy, area_m, title):
    users, priority, wp = np.asarray(users), np.asarray(priority, dtype=bool), np.asarray(waypoints)
    paths = np.asarray(paths_xy)  # [T, N, 2]
    ax.scatter(wp[:, 0], wp[:, 1], s=6, c="0.75", label="waypoints")
    ax.scatter(users[~priority, 0], users[~priority, 1], s=10, c="tab:green", alpha=0.6, label="normal users")
    ax.scatter(users[priority, 0], users[priority, 1], s=24, c="tab:red", marker="*", alpha=0.8, label="priority users")
    for n in range(paths.shape[1]):
        (line,) = ax.plot(paths[:, n, 0], paths[:, n, 1], "-", lw=1.8, label=f"UAV {n}")
        ax.plot(paths[0, n, 0], paths[0, n, 1], "o", color=line.get_color())
        ax.plot(paths[-1, n, 0], paths[-1, n, 1], "^", ms=10, color=line.get_color())
    ax.set(xlim=(0, area_m), ylim=(0, area_m), xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    ax.legend(loc="upper right", fontsize=7)


def _draw_results(ax, results: dict, area_m: float, title: str):
    paths = np.asarray(results["trajectory_xy"])
    _draw_paths(ax, results["users_xy"], results["priority"], paths.reshape(-1, 2), paths, area_m, title)
    if "users_xy_slots" in results:  # moving users: their positions over the cycle, faint
        moving = np.asarray(results["users_xy_slots"]).reshape(-1, 2)
        ax.scatter(moving[:, 0], moving[:, 1], s=1, c="0.6", alpha=0.25, zorder=0, label="users over the cycle")
        ax.legend(loc="upper right", fontsize=7)


def trajectories_side_by_side(panels: dict[str, dict], area_m: float = 1000.0):
    """Fig. 6 over one cycle: title -> results.json, one panel each (e.g. the best learner and the tracker)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 6), squeeze=False)
    for ax, (title, results) in zip(axes[0], panels.items()):
        _draw_results(ax, results, area_m, title)
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    """Write ``fig`` as a PNG atomically (folders made as needed), then close it."""
    from rl_uav.atomic import atomic_write

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def graph_map(graph, scenario, deployment_xy=None, title="Deployment"):
    """``deployment_map`` of a WaypointGraph on a scenario's users (first snapshot)."""
    return deployment_map(
        scenario.users[0], scenario.priority, graph.waypoints, graph.neighbours, graph.mask, deployment_xy, scenario.cfg.area_m, title
    )


def training_figures(scenario, graph, results: dict) -> dict:
    """The figures of one training run, from its results.json content: {name: Figure}."""
    import torch

    traj = torch.tensor(results["trajectory"])
    return {
        "deployment_map": graph_map(graph, scenario, graph.waypoints[traj[-1]], f"{results['graph']} + {results['algo']}: final positions"),
        "rate_cdf": rate_cdf(results["time_avg"]["per_user_mbps"], scenario.priority, "Per-user rate CDF (time-averaged, greedy)"),
        "trajectories": trajectories(scenario.users[0], scenario.priority, graph.waypoints, graph.waypoints[traj], scenario.cfg.area_m),
    }


# -- the comparison's figures (paper Figs. 1-6 and learning curves), from saved results ------


def throughput_bars(rows: list[dict], metric: str, title: str, ylabel: str = "throughput [Mbps]"):
    """Figs. 1 and 5 style: one bar per scheme (IQM), its 95 % interval, the paper's value as a tick."""
    rows = [r for r in rows if r["metric"] == metric]
    settings = sorted({r["setting"] for r in rows})
    fig, axes = plt.subplots(len(settings), 1, figsize=(max(6, 0.9 * len(rows) / max(len(settings), 1) + 2), 3.6 * len(settings)), squeeze=False)
    for ax, setting in zip(axes[:, 0], settings):
        rs = [r for r in rows if r["setting"] == setting]
        x = np.arange(len(rs))
        iqm = np.array([r["iqm"] for r in rs])
        err = np.array([[r["iqm"] - r["ci_low"] for r in rs], [r["ci_high"] - r["iqm"] for r in rs]])
        ax.bar(x, iqm, yerr=err, capsize=4, color="tab:blue", alpha=0.8, label="ours (IQM, 95 % CI)")
        paper = [(i, r["paper"]) for i, r in enumerate(rs) if r["paper"] != ""]
        if paper:
            ax.scatter([i for i, _ in paper], [p for _, p in paper], marker="_", s=400, c="tab:red", zorder=3, label="paper")
        ax.set_xticks(x, [r["name"] for r in rs], rotation=30, ha="right", fontsize=8)
        ax.set(ylabel=ylabel, title=f"{title}" + (f" — {setting}" if setting else ""))
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def deployment_panels(examples: dict[str, dict], area_m: float = 1000.0):
    """Fig. 2 style: each scheme's final UAV positions over the users (one run per scheme)."""
    names = list(examples)
    cols = min(4, max(len(names), 1))
    rows_ = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(rows_, cols, figsize=(3.2 * cols, 3.2 * rows_), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, name in zip(axes.ravel(), names):
        r = examples[name]
        ax.set_axis_on()
        users, prio = np.asarray(r["users_xy"]), np.asarray(r["priority"], dtype=bool)
        final = np.asarray(r["trajectory_xy"])[-1]
        ax.scatter(users[~prio, 0], users[~prio, 1], s=6, c="tab:green", alpha=0.6)
        ax.scatter(users[prio, 0], users[prio, 1], s=14, c="tab:red", marker="*")
        ax.scatter(final[:, 0], final[:, 1], s=90, c="k", marker="^")
        ax.set(xlim=(0, area_m), ylim=(0, area_m), aspect="equal", title=name)
        ax.tick_params(labelsize=6)
    fig.suptitle("Final UAV positions (^) over priority (*) and normal users, scenario seed of the first run")
    fig.tight_layout()
    return fig


def rate_cdf_by_scheme(per_scheme: dict[str, tuple[np.ndarray, np.ndarray]]):
    """Fig. 3 style: per-user rate CDF by tier, pooled over runs, one curve per scheme.

    ``per_scheme``: name -> (rates ``[R, K]``, priority ``[R, K]`` bool)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, tier, want in [(axes[0], "priority users", True), (axes[1], "normal users", False)]:
        for name, (rates, prio) in per_scheme.items():
            x = np.sort(np.asarray(rates)[np.asarray(prio) == want])
            if len(x):
                ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=name)
        ax.set(xlabel="time-averaged rate [Mbps]", title=tier, ylim=(0, 1))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("CDF")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def curves_with_bands(curves: dict[str, tuple], xlabel: str, ylabel: str, title: str):
    """Figs. 4 and the learning curves: IQM per x with its 95 % band, one line per scheme.

    ``curves``: name -> (x ``[T]``, iqm ``[T]``, low ``[T]``, high ``[T]``)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, (x, mid, low, high) in curves.items():
        (line,) = ax.plot(x, mid, label=name)
        ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def trajectory_of_results(results: dict, area_m: float = 1000.0, title: str = "Trajectories"):
    """Fig. 6 style from a results.json: the greedy paths of the first evaluation rollout."""
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_results(ax, results, area_m, title)
    fig.tight_layout()
    return fig
