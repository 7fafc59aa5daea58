"""``oracle``: the best deployment of every slot, with no hop limit: an upper bound.

In slot t the UAVs are at argmax_D U(D, t) over deployments of N UAVs on the waypoints
(exhaustive within ``exhaustive_limit``, one pass for every snapshot, else greedy
additions and swaps per snapshot). It runs on the same waypoints with every pair
connected, so it is scored by the same greedy rollouts, starts and fading draws as
everything else; its time average is (1/T) sum_t U(D_t*, t) >= every hop-limited policy's.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.condensation.graph import neighbour_table
from rl_uav.errors import check_choice, check_finite_fields, check_range
from rl_uav.planners.base import Planner
from rl_uav.planners.utility import CHANNEL_MODELS, best_subsets


@dataclass
class OracleConfig:
    name: str = "oracle"
    exhaustive_limit: int = 20_000_000  # C(M + N - 1, N) above this: greedy additions + swaps per snapshot
    channel_model: str = "textbook"  # in a city: plan on the sigmoid (textbook) or on the city (city)

    def validate(self, prefix: str = "algo") -> OracleConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.exhaustive_limit", self.exhaustive_limit, 1, 10**15)
        check_choice(f"{prefix}.channel_model", self.channel_model, CHANNEL_MODELS)
        return self


def without_hop_limit(graph: WaypointGraph) -> WaypointGraph:
    """The same waypoints (same ids, same deployment) with an edge between every pair."""
    neighbours, mask = neighbour_table(graph.waypoints, float("inf"))
    meta = {**graph.meta, "hop_limit": False}
    return WaypointGraph(graph.waypoints, neighbours, mask, graph.hop_m, graph.deployment, dict(graph.diagnostics), meta)


def best_per_snapshot(utility, num_waypoints: int, limit: int) -> tuple[torch.Tensor, torch.Tensor, str]:
    """(the best deployment of every snapshot ``[S, N]``, its U ``[S]``, the search used)."""
    s = utility.table.num_snapshots
    return best_subsets(utility.per_snapshot, num_waypoints, utility.num_uavs, s, limit)


class Oracle(Planner):
    config_class = OracleConfig
    hop_limited = False
    seed_free = True  # plans on the mean channel of the task: the same decisions in every run

    @property
    def searched(self) -> tuple[torch.Tensor, torch.Tensor, str]:
        """(the best deployment of every snapshot [S, N], its U [S], the search used); searched once
        per utility, so the runs that share it (``Planner.seed_free``) share the search."""
        key = ("oracle", self.graph.num_waypoints, self.cfg.exhaustive_limit)
        if key not in self.utility.searches:
            self.utility.searches[key] = best_per_snapshot(self.utility, self.graph.num_waypoints, self.cfg.exhaustive_limit)
        return self.utility.searches[key]

    def next_waypoints(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        best = self.searched[0][self.utility.snapshot(slot + 1)]
        return best.expand_as(waypoint)

    def summary(self) -> dict:
        _, values, search = self.searched
        return {"mean_channel_utility": float(values @ self.utility.slot_weights()), "search": search}
