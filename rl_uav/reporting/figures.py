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
    users, priority, wp = np.asarray(users), np.asarray(priority, dtype=bool), np.asarray(waypoints)
    paths = np.asarray(paths_xy)  # [T, N, 2]
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.scatter(wp[:, 0], wp[:, 1], s=6, c="0.75", label="waypoints")
    ax.scatter(users[~priority, 0], users[~priority, 1], s=10, c="tab:green", alpha=0.6, label="normal users")
    ax.scatter(users[priority, 0], users[priority, 1], s=24, c="tab:red", marker="*", alpha=0.8, label="priority users")
    for n in range(paths.shape[1]):
        (line,) = ax.plot(paths[:, n, 0], paths[:, n, 1], "-", lw=1.8, label=f"UAV {n}")
        ax.plot(paths[0, n, 0], paths[0, n, 1], "o", color=line.get_color())
        ax.plot(paths[-1, n, 0], paths[-1, n, 1], "^", ms=10, color=line.get_color())
    ax.set(xlim=(0, area_m), ylim=(0, area_m), xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    ax.legend(loc="upper right", fontsize=7)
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
