"""``static_best``: the one deployment with the best time-averaged mean-channel utility.

D* = argmax over deployments D (N waypoints, repeats allowed) of (1/T) sum_{t=1..T} U(D, t):
exhaustive over all C(M + N - 1, N) of them within ``exhaustive_limit`` (for static users it is
the exhaustive optimum of U on the graph), else greedy additions and best single swaps
(a local optimum, recorded as ``search: greedy_swap``).

``start: fixed`` (default): like every learner, the UAVs start from the fixed starts and
fly the fewest-hop legal path to D* (each UAV to the target of the fewest-hop
assignment, re-taken every slot, so the total hops left drop every slot), then hold.
``start: deployment``: held at D* from slot 0, as the static schemes are.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import torch

from rl_uav.errors import check_choice, check_finite_fields, check_range
from rl_uav.planners.base import Planner
from rl_uav.planners.utility import CHANNEL_MODELS, assign_targets, best_subsets, hop_distances, hops_left


@dataclass
class StaticBestConfig:
    name: str = "static_best"
    start: str = "fixed"  # fixed: fly from the fixed starts | deployment: hold from slot 0
    exhaustive_limit: int = 20_000_000  # C(M + N - 1, N) above this: greedy additions + swaps
    channel_model: str = "textbook"  # in a city: plan on the sigmoid (textbook) or on the city (city)

    def validate(self, prefix: str = "algo") -> StaticBestConfig:
        check_finite_fields(self, prefix)
        check_choice(f"{prefix}.start", self.start, ["fixed", "deployment"])
        check_range(f"{prefix}.exhaustive_limit", self.exhaustive_limit, 1, 10**15)
        check_choice(f"{prefix}.channel_model", self.channel_model, CHANNEL_MODELS)
        return self


def best_static_deployment(utility, num_waypoints: int, limit: int) -> tuple[torch.Tensor, float, str]:
    """(D* ``[N]``, its time-averaged U, the search used); made once per utility and limit."""
    key = ("static_best", num_waypoints, limit)
    if key not in utility.searches:
        utility.searches[key] = _search(utility, num_waypoints, limit)
    return utility.searches[key]


def _search(utility, num_waypoints: int, limit: int) -> tuple[torch.Tensor, float, str]:
    weights = utility.slot_weights()  # [S]

    def score(ids):
        return (utility.per_snapshot(ids) @ weights).unsqueeze(-1)  # [B, 1]

    ids, value, search = best_subsets(score, num_waypoints, utility.num_uavs, 1, limit)
    return ids[0], float(value[0]), search


class StaticBest(Planner):
    config_class = StaticBestConfig
    seed_free = True  # plans on the mean channel of the task: the same decisions in every run

    @property
    def deployment(self) -> torch.Tensor:
        # best_static_deployment searches once per utility, and planners sharing it share the search
        return best_static_deployment(self.utility, self.graph.num_waypoints, self.cfg.exhaustive_limit)[0]

    @cached_property
    def hops(self) -> torch.Tensor:
        return hop_distances(self.graph)

    def eval_start(self) -> torch.Tensor | None:
        return self.deployment if self.cfg.start == "deployment" else None

    def next_waypoints(self, waypoint: torch.Tensor, slot: int) -> torch.Tensor:
        left = hops_left(self.graph, self.hops, waypoint, assign_targets(waypoint, self.deployment, self.hops))  # [B, N, D]
        # the neighbour one hop closer (hover, listed first, once there)
        return self.graph.neighbours[waypoint].gather(-1, left.argmin(-1, keepdim=True)).squeeze(-1)

    def summary(self) -> dict:
        ids, value, search = best_static_deployment(self.utility, self.graph.num_waypoints, self.cfg.exhaustive_limit)
        return {"deployment": ids.tolist(), "mean_channel_utility": value, "search": search}
