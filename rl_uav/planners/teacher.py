"""``StaticBestTeacher``: the ``static_best`` planner as a teacher for a learner that sees the users.

A policy trained for any user layout (``scenario.resample=episode``) learns from
PPO's reward alone to stay below a planner that knows the channel (README). With
``algo.teacher=static_best`` a transform of its training environment
(:class:`rl_uav.envs.transforms.TeacherLabels`) also tells it, in every state of its own
episodes, the move ``static_best`` would make there: the state is the student's, the
label the teacher's, as in DAgger, and the learner adds the teacher's moves to its
loss with a weight that decays to zero (kickstarting), so PPO has the last word.

The teacher of an episode flies the fewest-hop path to the best static deployment of
that episode's users on the mean channel (re-assigning UAVs to targets every slot, as
``static_best`` does), then holds it. The deployment is searched by greedy additions
and best single swaps (``static_best``'s search above its exhaustive limit) for all
environments of a batch at once, when their layouts are drawn.

The label is the set of the teacher's moves, not one of them: on the grid, several moves
often bring a UAV one hop closer to its target, and ``static_best`` takes the first
listed, which a student cannot guess. Only the transform calls it: the learner reads
``("agents", "teacher_moves")`` and never the channel. Evaluation environments have no
teacher.
"""

from __future__ import annotations

from functools import cached_property

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.physics import CandidateGainTable, ChannelConfig, uplink_from_gains, weighted_utility_mbps
from rl_uav.planners.utility import assign_targets, hop_distances, hops_left


def batched_greedy_swap(score, num_envs: int, num_waypoints: int, num_uavs: int) -> torch.Tensor:
    """A local optimum of ``score`` over N distinct waypoints, for E problems at once ``[E, N]`` (sorted).

    ``score(ids [E, C, N]) -> [E, C]`` (higher is better). Per problem the same search as
    :func:`rl_uav.condensation.exhaustive.greedy_swap_best`: greedy additions, then the best
    single swap while one improves (first of ties); a problem whose swaps stopped improving
    keeps its deployment while the others go on."""
    e, m, n = num_envs, num_waypoints, num_uavs
    rows = torch.arange(e)
    cand = torch.arange(m)
    chosen = torch.zeros(e, 0, dtype=torch.long)
    for i in range(n):  # greedy additions: the waypoint that adds the most
        trial = torch.cat([chosen.unsqueeze(1).expand(e, m, i), cand.view(1, m, 1).expand(e, m, 1)], -1)  # [E, M, i + 1]
        taken = (chosen.unsqueeze(1) == cand.view(1, m, 1)).any(-1)  # [E, M]
        pick = score(trial).masked_fill(taken, float("-inf")).argmax(-1)
        chosen = torch.cat([chosen, pick.unsqueeze(1)], 1)
    best = score(chosen.unsqueeze(1)).squeeze(1)
    slot = torch.arange(n).repeat_interleave(m)  # swap k puts candidate k % M in slot k // M
    free_of = cand.repeat(n)
    active = torch.ones(e, dtype=torch.bool)
    while bool(active.any()):
        trial = chosen.unsqueeze(1).expand(e, n * m, n).clone()
        trial[:, torch.arange(n * m), slot] = free_of
        taken = (chosen.unsqueeze(1) == free_of.view(1, -1, 1)).any(-1)  # [E, N M]: already deployed
        value, k = score(trial).masked_fill(taken, float("-inf")).max(-1)
        better = active & (value > best + 1e-12 * best.abs())
        chosen = torch.where(better.unsqueeze(1), trial[rows, k], chosen)
        best = torch.where(better, value, best)
        active = better
    return chosen.sort(-1).values


class StaticBestTeacher:
    """``static_best``'s move in any state, for environments with a layout each."""

    name = "static_best"

    def __init__(self, graph: WaypointGraph, channel: ChannelConfig, num_uavs: int):
        self.graph, self.channel, self.num_uavs = graph, channel, num_uavs

    @cached_property
    def hops(self) -> torch.Tensor:
        return hop_distances(self.graph)

    def deployments(self, table: CandidateGainTable, snapshots: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """The deployment ``[E, N]`` the teacher holds for users of ``snapshots`` ``[E]`` of ``table``,
        with the tier ``weights`` ``[K]``: greedy additions and swaps on the mean-channel utility."""

        def score(ids):  # [E, C, N] -> U [E, C]
            gains = table.gains(ids, snapshots.view(-1, 1).expand(ids.shape[:-1]))
            return weighted_utility_mbps(uplink_from_gains(gains, self.channel).rate_bps, weights)

        return batched_greedy_swap(score, snapshots.shape[0], self.graph.num_waypoints, self.num_uavs)

    def assigned(self, waypoint: torch.Tensor, deployment: torch.Tensor) -> torch.Tensor:
        """The waypoint of ``deployment`` ``[B, N]`` each UAV at ``waypoint`` ``[B, N]`` flies to now
        ``[B, N]``: the UAVs re-assigned to it every slot with the fewest total hops, as ``static_best`` flies."""
        return assign_targets(waypoint, deployment, self.hops)

    def moves(self, waypoint: torch.Tensor, deployment: torch.Tensor) -> torch.Tensor:
        """Which moves ``[B, N, D]`` (bool) of each UAV at ``waypoint`` ``[B, N]`` leave the fewest hops
        to its target (:meth:`assigned`) in ``deployment`` ``[B, N]``: one hop closer, or hover once
        there. ``static_best`` takes the first of them."""
        left = hops_left(self.graph, self.hops, waypoint, self.assigned(waypoint, deployment))  # [B, N, D]
        return left == left.amin(-1, keepdim=True)
