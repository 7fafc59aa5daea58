"""What the planners know and learners never see: the mean-channel utility of any
deployment in any slot, searches over deployments, and hop distances on the graph.

In a city (``channel.los_model=city``) a planner knows the statistical model only
(``algo.channel_model=textbook``, the default): its U is the sigmoid's, while the rollouts
that score it run on the city. With ``algo.channel_model=city`` it plans on the city itself.

U(D, t) is the weighted utility T of Section 2 (w_pr sum R_pri + w_nr sum R_nr, Mbps)
of UAVs at waypoints D during slot t, on the mean channel (no fading draw), with the
users of slot t's snapshot. A planner optimises U; its result is then scored by the
same faded greedy rollouts as every learner.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict

import torch

from rl_uav.condensation import WaypointGraph
from rl_uav.condensation.graph import assign_targets, fewest_hops  # noqa: F401 (the planners import assign_targets from here)
from rl_uav.condensation.exhaustive import greedy_swap_best, unrank_combinations
from rl_uav.progress import bar
from rl_uav.physics import CandidateGainTable, ChannelConfig, Scenario, tier_weights, uplink_from_gains, weighted_utility_mbps
from rl_uav.physics.channel import city_of

#: links ([N, K] per deployment) evaluated per call: small enough to stay in cache
#: (measured here: 0.69 M deployments/s at 2^18 links, N = 3, K = 100, against 0.33 at 2^22)
CHUNK_LINKS = 2**18


#: what a planner plans with in a city (``algo.channel_model``): the statistical sigmoid, as a
#: practitioner without a city map would (textbook), or the city itself (city: an upper reference)
CHANNEL_MODELS = ("textbook", "city")


def planning_city(channel_model: str, task):
    """The city a planner plans on: the task's with ``channel_model=city``, else None (the sigmoid).
    Without a city (``channel.los_model=sigmoid``) both are the same model."""
    return city_of(task.channel, task.scenario) if channel_model == "city" else None


def tensor_digest(*tensors: torch.Tensor, text: str = "") -> str:
    """A content hash of tensors (dtype, shape and bytes) and a text."""
    h = hashlib.sha256(text.encode())
    for t in tensors:
        t = t.detach().contiguous().cpu()
        h.update(f"{t.dtype}{tuple(t.shape)};".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.float().numpy().tobytes())
    return h.hexdigest()


#: the utilities of the tasks this process planned on lately (content hash -> SlotUtility): the
#: jobs of one batched multirun that differ only in their learning seed plan on the same task, and
#: a seed-free planner's searches and decisions (``Planner.seed_free``) are then made once for all
_SHARED: OrderedDict[str, "SlotUtility"] = OrderedDict()
#: what the kept utilities may hold (their gain tables): the newest is always kept, older ones
#: while the total stays under this, so a big task (scale20 with moving users) keeps only itself
_SHARED_BYTES = 256 * 2**20


def _nbytes(utility: "SlotUtility") -> int:
    tensors = [v for v in vars(utility.table).values() if isinstance(v, torch.Tensor)]
    return sum(t.element_size() * t.numel() for t in tensors)


def shared_utility(graph: WaypointGraph, scenario: Scenario, channel: ChannelConfig, city=None) -> "SlotUtility":
    """The SlotUtility of this task, made once per process for the same content: the waypoints,
    the users (every snapshot) and their tiers, the scenario's and channel's settings (which fix the
    city, when there is one) and whether it plans on the city."""
    key = tensor_digest(graph.waypoints, scenario.users, scenario.priority,
                        text=f"{scenario.cfg!r};{channel!r};{'city' if city is not None else 'model'}")
    if key in _SHARED:
        _SHARED.move_to_end(key)
        return _SHARED[key]
    made = _SHARED[key] = SlotUtility(graph, scenario, channel, city)
    while len(_SHARED) > 1 and sum(_nbytes(u) for u in _SHARED.values()) > _SHARED_BYTES:
        _SHARED.popitem(last=False)
    return made


class SlotUtility:
    """U(D, t) of waypoint deployments ``[..., N]``, batched, chunked to bounded memory.

    ``city``: the links' true LoS states (None: the sigmoid's mean channel, the model)."""

    def __init__(self, graph: WaypointGraph, scenario: Scenario, channel: ChannelConfig, city=None):
        self.scenario, self.channel, self.city = scenario, channel, city
        self.table = CandidateGainTable(graph.waypoints, scenario.users, scenario.cfg.altitude_m, channel, city)
        self.weights = tier_weights(scenario.priority, channel)
        self.horizon = scenario.cfg.horizon
        self.num_uavs = scenario.cfg.num_uavs
        self.searches: dict = {}  # searches already made on this utility (planners sharing it reuse them)

    def snapshot(self, slot):
        return self.scenario.snapshot_index(slot)

    def __call__(self, ids: torch.Tensor, slot: torch.Tensor | int) -> torch.Tensor:
        """U of ``ids`` ``[..., N]`` in ``slot`` (an int, or a long tensor broadcastable to
        ``ids.shape[:-1]``), ``[...]``."""
        snap = self.snapshot(slot)
        lead = ids.shape[:-1]
        if isinstance(snap, int):
            snap_flat = None
        else:
            snap_flat = torch.as_tensor(snap).expand(lead).reshape(-1)
        flat = ids.reshape(-1, ids.shape[-1])
        step = max(1, CHUNK_LINKS // (flat.shape[1] * self.scenario.num_users))
        out = []
        for i in range(0, flat.shape[0], step):  # chunks of deployments, to bound memory
            s = snap if snap_flat is None else snap_flat[i : i + step]
            gains = self.table.gains(flat[i : i + step], s)
            out.append(weighted_utility_mbps(uplink_from_gains(gains, self.channel).rate_bps, self.weights))
        return torch.cat(out).view(lead) if out else ids.new_zeros(lead, dtype=torch.float32)

    def per_snapshot(self, ids: torch.Tensor) -> torch.Tensor:
        """U of ``ids`` ``[B, N]`` against every user snapshot, ``[B, S]``."""
        s = self.table.num_snapshots
        snaps = torch.arange(s)
        b = ids.shape[0]
        return self(ids.unsqueeze(1).expand(b, s, ids.shape[-1]), snaps.unsqueeze(0).expand(b, s))

    def slot_weights(self) -> torch.Tensor:
        """How often each snapshot is the users' snapshot over slots 1..T, normalised ``[S]``:
        the time average of U over an episode is ``per_snapshot @ slot_weights``."""
        snaps = self.snapshot(torch.arange(1, self.horizon + 1))
        return torch.bincount(snaps, minlength=self.table.num_snapshots).float() / self.horizon


def best_subsets(score, num_waypoints: int, num_uavs: int, num_objectives: int, limit: int) -> tuple[torch.Tensor, torch.Tensor, str]:
    """The best deployment of N UAVs on the waypoints for each of Q objectives at once.

    ``score(ids [B, N]) -> [B, Q]`` (higher is better). A deployment is a multiset: two
    UAVs may share a waypoint, as they may in the environment (the second then serves
    nobody), so the result bounds every policy's. Exhaustive over all C(M + N - 1, N)
    multisets when that is within ``limit`` (one pass serves every objective); else, per
    objective, greedy additions then best single swaps over distinct waypoints until
    none improves (a local optimum). Returns (ids ``[Q, N]``, scores ``[Q]``,
    "exhaustive" or "greedy_swap").
    """
    total = math.comb(num_waypoints + num_uavs - 1, num_uavs)
    if total <= limit:
        best = torch.full((num_objectives,), float("-inf"))
        best_ids = torch.zeros(num_objectives, num_uavs, dtype=torch.long)
        chunk = max(256, 2**16 // num_objectives)  # deployments per call of score
        shift = torch.arange(num_uavs)
        for start in bar(range(0, total, chunk), desc="planner: exhaustive search", unit="chunk"):
            # c_0 < c_1 < ... over M + N - 1 items, minus (0, 1, ..., N-1): a multiset of waypoints
            ids = unrank_combinations(torch.arange(start, min(total, start + chunk)), num_waypoints + num_uavs - 1, num_uavs) - shift
            s = score(ids)  # [B, Q]
            top, arg = s.max(0)
            better = top > best
            best = torch.where(better, top, best)
            best_ids[better] = ids[arg[better]]
        return best_ids, best, "exhaustive"
    ids = torch.stack([greedy_swap_best(lambda d, q=q: -score(d)[:, q], num_waypoints, num_uavs) for q in range(num_objectives)])
    return ids, score(ids).gather(1, torch.arange(num_objectives).unsqueeze(1)).squeeze(1), "greedy_swap"


def hop_distances(graph: WaypointGraph) -> torch.Tensor:
    """Fewest hops between every pair of waypoints ``[M, M]``."""
    return fewest_hops(graph.neighbours, graph.mask)


def hops_left(graph: WaypointGraph, dist: torch.Tensor, waypoint: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Hops from each move of the UAVs at ``waypoint`` ``[B, N]`` to their ``target`` ``[B, N]``,
    ``[B, N, D]``; an illegal move counts M + 1 (more than any path)."""
    nb = graph.neighbours[waypoint]  # [B, N, D]
    return dist[nb, target.unsqueeze(-1)].masked_fill(~graph.mask[waypoint], graph.num_waypoints + 1)
