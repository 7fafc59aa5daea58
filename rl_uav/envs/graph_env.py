"""``GraphEnv``: N UAVs moving on a waypoint graph, as a batched multi-agent TorchRL env.

Agent n's state is its waypoint; its action is an index into the padded
neighbour list of that waypoint (masked); the next waypoint is the chosen
neighbour. ``reward="global"`` (the paper): every agent gets the weighted utility
T[t] in Mbps at the new positions. ``reward="difference"``: agent n gets
T - T(without UAV n), computed exactly from N+1 deployments that share the slot's
fading draw; T stays the potential of the game (a unilateral move changes both by
the same amount) and a UAV co-located with another earns 0. ``reward_channel="mean"``
computes the reward on the mean channel (no fading draw) while the reported metrics
stay faded: a learner then learns from the expected utility of its positions instead
of one noisy draw of it. An episode is ``horizon`` slots and ends there.

Keys (batch ``[B]``, group ``"agents"`` with shape ``[B, N]``):
    ("agents", "waypoint")      long [B, N]     current waypoint ids
    ("agents", "position")      float [B, N, 2] position / area, in [0, 1]
    ("agents", "slot")          long [B, N, 1]  slot index t (same for all agents)
    ("agents", "neighbours")    long [B, N, D]  waypoint id behind each action
    ("agents", "action_mask")   bool [B, N, D]  legal actions
    ("agents", "observation")   float [B, N, D + 3]  the flat observation of a standard MARL
                                policy: [position x, y (2), slot / horizon (1), action_mask as
                                0./1. (D)], every field cast to float
    ("agents", "action")        long [B, N]     chosen neighbour index
    ("agents", "reward")        float [B, N, 1] the shared reward
    "done", "terminated", "truncated"                   bool [B, 1]     the episode's end
    ("agents", "done" | "terminated" | "truncated")      bool [B, N, 1]  the same per agent (as
                                VMAS's TorchRL wrapper gives them: what MARL losses and GAE read)
    "total_mbps", "priority_mbps", "outage_fraction", "utility"   float [B, 1]
    "illegal_moves"             float [B, 1]    moves outside the mask taken this slot (each flown as a hover)
    "per_user_mbps"             float [B, K]
With ``user_features=True`` (for learners that see the users; off for tabular IQL):
    ("agents", "user_gain_db")  float [B, N, K] mean-channel gain [dB] from the UAV's
                                current waypoint to every user (the gain table: no new physics;
                                in a city the statistical sigmoid's, never the city's)
    ("agents", "neighbour_position")  float [B, N, D, 2] each move's waypoint / area
    ("agents", "neighbour_gain_db")   float [B, N, D, K] the same gains from each move's waypoint
    "users"                     float [B, K, 3] user x / area, y / area, tier (1 = priority)

Masks. The action spec's mask is kept current, so ``rand_action`` is legal on this
env itself; wrappers (``TransformedEnv``, ``SerialEnv``, ``ParallelEnv``) and a
``Collector``'s default random policy hold copies of the spec that never see it. So an
illegal move is not an error by default (``illegal_action="hover"``): the UAV hovers
(action 0, the waypoint itself, is legal everywhere) and the slot's ``illegal_moves``
counts it; every rl_uav learner reads ``("agents", "action_mask")`` and never takes one, so
its dynamics are those of a legal move. ``illegal_action="raise"`` refuses the step
instead, for a policy that must be held to the mask; :func:`masked` (TorchRL's
``ActionMask``) gives a wrapper a spec that follows the mask.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from rl_uav.condensation import WaypointGraph
from rl_uav.physics import (
    CandidateGainTable,
    ChannelConfig,
    Scenario,
    draw_layouts,
    rayleigh_fading,
    tier_weights,
    uplink_from_gains,
    uplink_metrics,
    weighted_utility_mbps,
)
from rl_uav.errors import check_choice
from rl_uav.physics.channel import city_of

INFO_KEYS = ("total_mbps", "priority_mbps", "outage_fraction", "utility")
REWARDS = ("global", "difference")
REWARD_CHANNELS = ("faded", "mean")
ILLEGAL_ACTIONS = ("hover", "raise")
#: the action that keeps a UAV where it is: neighbour 0 of every waypoint is the waypoint itself
HOVER = 0
#: TorchRL's multi-agent convention: the group every agent key sits under
GROUP = "agents"


class GraphEnv(EnvBase):
    batch_locked = True
    #: the rows are this many independent runs (``rl_uav.envs.runs``), each run's physics its own bits
    physics_blocks = 1

    def __init__(
        self,
        graph: WaypointGraph,
        scenario: Scenario,
        channel: ChannelConfig,
        batch_size: int = 1,
        seed: int = 0,
        fixed_start: torch.Tensor | None = None,
        reward: str = "global",
        user_features: bool = False,
        reward_channel: str = "faded",
        resample: bool = False,
        illegal_action: str = "hover",
    ):
        check_choice("algo.reward", reward, REWARDS)
        check_choice("illegal_action", illegal_action, ILLEGAL_ACTIONS)
        self.illegal_action = illegal_action
        check_choice("algo.reward_channel", reward_channel, REWARD_CHANNELS)
        self.reward_channel = reward_channel
        super().__init__(batch_size=torch.Size([batch_size]), device="cpu")
        self.reward_mode = reward
        self.user_features = user_features
        self.graph, self.scenario, self.channel = graph, scenario, channel
        self.num_agents = scenario.cfg.num_uavs
        # -- the standard multi-agent task's attributes (VMAS's / BenchMARL's names) --
        self.n_agents = self.num_agents
        self.group_map = {GROUP: [f"agent_{i}" for i in range(self.num_agents)]}
        self.horizon = scenario.cfg.horizon
        self.fixed_start = fixed_start
        m, d = graph.neighbours.shape
        k = scenario.num_users
        # mean gains of every waypoint to every user, per user snapshot: a step is a gather
        self.city = city_of(channel, scenario)  # the true channel's city (None: the sigmoid's mean)
        self.table, self.model_table = self.gain_tables(scenario.users)
        # resample (training with scenario.resample=episode): each environment's episode has a
        # layout of its own, drawn at its reset; snapshot b of the table is environment b's users
        if resample and (scenario.num_snapshots > 1):
            raise ValueError("GraphEnv: resample draws layouts of static users, and this scenario's users move")
        self.resample = resample
        self._users = scenario.users[0].expand(batch_size, -1, -1).clone() if self.resample else None
        self.weights = tier_weights(scenario.priority, channel)
        self.norm_xy = graph.waypoints / scenario.cfg.area_m
        self.waypoint_tables = {"mask": graph.mask, "neighbours": graph.neighbours, "position": self.norm_xy}
        self._agent_ids = torch.arange(self.num_agents)
        n = self.num_agents
        # row n: the other UAVs' ids, for the deployment "without UAV n" [N, N-1]
        self._others = torch.arange(n).expand(n, n)[~torch.eye(n, dtype=torch.bool)].view(n, n - 1)
        self._set_seed(seed)

        self.declare_specs(batch_size, m, d, k)
        b, n = batch_size, self.num_agents
        self._waypoint = torch.zeros(b, n, dtype=torch.long)
        self._slot = torch.zeros(b, dtype=torch.long)

    def declare_specs(self, batch_size: int, m: int, d: int, k: int) -> None:
        """The specs of ``batch_size`` episodes on a graph of ``m`` waypoints and ``d`` moves per
        waypoint, with ``k`` users (see the module's docstring for every key)."""
        b, n, user_features = batch_size, self.num_agents, self.user_features
        agents = (b, n)
        self.observation_spec = Composite(
            agents=Composite(
                waypoint=Categorical(m, shape=agents, dtype=torch.long),
                position=Bounded(0.0, 1.0, shape=(*agents, 2)),
                slot=Bounded(0, self.horizon, shape=(*agents, 1), dtype=torch.long),
                neighbours=Bounded(0, m - 1, shape=(*agents, d), dtype=torch.long),
                action_mask=Categorical(2, shape=(*agents, d), dtype=torch.bool),
                # the flat observation (see the module's docstring): position, slot / horizon, mask
                observation=Bounded(0.0, 1.0, shape=(*agents, d + 3)),
                **(
                    {"user_gain_db": Unbounded(shape=(*agents, k)), "neighbour_position": Bounded(0.0, 1.0, shape=(*agents, d, 2)),
                     "neighbour_gain_db": Unbounded(shape=(*agents, d, k))}
                    if user_features else {}
                ),
                shape=agents,
            ),
            **({"users": Unbounded(shape=(b, k, 3))} if user_features else {}),
            **{key: Unbounded(shape=(b, 1)) for key in INFO_KEYS},
            illegal_moves=Bounded(0.0, float(n), shape=(b, 1)),
            per_user_mbps=Unbounded(shape=(b, k)),
            shape=(b,),
        )
        self.action_spec = Composite(
            agents=Composite(action=Categorical(d, shape=agents, dtype=torch.long, mask=torch.ones(*agents, d, dtype=torch.bool)), shape=agents),
            shape=(b,),
        )
        self.reward_spec = Composite(agents=Composite(reward=Unbounded(shape=(*agents, 1)), shape=agents), shape=(b,))
        self.done_spec = Composite(
            done=Categorical(2, shape=(b, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(b, 1), dtype=torch.bool),
            truncated=Categorical(2, shape=(b, 1), dtype=torch.bool),
            # the same per agent, beside the root ones (as VMAS's TorchRL wrapper gives them)
            agents=Composite(
                done=Categorical(2, shape=(*agents, 1), dtype=torch.bool),
                terminated=Categorical(2, shape=(*agents, 1), dtype=torch.bool),
                truncated=Categorical(2, shape=(*agents, 1), dtype=torch.bool),
                shape=agents,
            ),
            shape=(b,),
        )

    # -- TorchRL hooks -------------------------------------------------------------
    def _set_seed(self, seed: int | None):
        self.rng = torch.Generator().manual_seed(int(seed if seed is not None else 0))

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b = self.batch_size[0]
        which = torch.ones(b, dtype=torch.bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            which = tensordict.get("_reset").reshape(b)
        self._waypoint[which] = self.start_waypoints(which)
        self._slot[which] = 0
        if self.resample:
            seeds = torch.randint(0, 2**62, (int(which.sum()),), generator=self.rng)
            self._users[which] = draw_layouts(self.scenario, seeds)
            self.table, self.model_table = self.gain_tables(self._users)
        zeros = torch.zeros(b, 1)
        info = {key: zeros for key in INFO_KEYS}
        info["per_user_mbps"] = torch.zeros(b, self.scenario.num_users)
        info["illegal_moves"] = zeros
        out = self._observation(info)
        self._set_done(out, torch.zeros(b, 1, dtype=torch.bool))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(("agents", "action"))
        legal = self.at_waypoints("mask", self._waypoint).gather(-1, action.unsqueeze(-1)).squeeze(-1)
        illegal = ~legal
        if bool(illegal.any()):
            if self.illegal_action == "raise":
                raise ValueError("GraphEnv: an action outside ('agents', 'action_mask') was taken (illegal_action=raise)")
            action = torch.where(illegal, HOVER, action)  # the UAV stays: counted in illegal_moves
        self._waypoint = self.at_waypoints("neighbours", self._waypoint).gather(-1, action.unsqueeze(-1)).squeeze(-1)
        self._slot = self._slot + 1
        metrics, reward = self.slot_metrics(self._waypoint, self._slot)
        info = {key: metrics[key].unsqueeze(-1) for key in INFO_KEYS}
        info["per_user_mbps"] = metrics["per_user_mbps"]
        info["illegal_moves"] = illegal.sum(-1, keepdim=True, dtype=torch.float32)
        out = self._observation(info)
        out.set(("agents", "reward"), reward.unsqueeze(-1))
        self._set_done(out, (self._slot >= self.horizon).unsqueeze(-1))
        return out

    def _set_done(self, out: TensorDictBase, done: torch.Tensor) -> None:
        """The episode's end ``[B, 1]`` at the root and per agent ``[B, N, 1]``. The horizon
        is a time limit, not a terminal state: an observation without the slot cannot tell
        how close it is, so learners bootstrap past it (``terminated`` stays False)."""
        for key, value in (("done", done), ("terminated", torch.zeros_like(done)), ("truncated", done)):
            out.set(key, value.clone())
            out.set((GROUP, key), value.unsqueeze(-2).expand(-1, self.num_agents, 1).clone())

    # -- pieces --------------------------------------------------------------------
    def gain_tables(self, users: torch.Tensor) -> tuple[CandidateGainTable, CandidateGainTable]:
        """(the true channel's table: rewards and metrics; the statistical model's: what the
        user features and the teacher see). Without a city they are one table; in a city
        (``channel.los_model=city``) a learner's observations never carry the city."""
        true = CandidateGainTable(self.graph.waypoints, users, self.scenario.cfg.altitude_m, self.channel, self.city)
        if self.city is None:
            return true, true
        return true, CandidateGainTable(self.graph.waypoints, users, self.scenario.cfg.altitude_m, self.channel)

    def at_waypoints(self, table: str, waypoint: torch.Tensor) -> torch.Tensor:
        """``waypoint_tables[table]`` (the graph's ``[M, ...]`` mask, neighbours or positions)
        read at the UAVs' waypoints ``[B, N]``. (A stack of graphs, ``rl_uav.envs.runs``, reads
        each row's own.)"""
        return self.waypoint_tables[table][waypoint]

    def snapshot(self, slot: torch.Tensor) -> torch.Tensor:
        """Which snapshot of the gain table each environment is in ``[B]``: its slot's in the
        mobility cycle, or, with resampled layouts, its own."""
        return torch.arange(slot.shape[0]) if self.resample else self.scenario.snapshot_index(slot)

    def start_waypoints(self, which: torch.Tensor) -> torch.Tensor:
        """Start waypoints ``[count, N]`` of the episodes flagged in ``which`` ``[B]``: the fixed
        start if set (one ``[N]`` for all, or one row per episode ``[B, N]``), else N distinct
        random waypoints per episode (seeded)."""
        count = int(which.sum())
        if self.fixed_start is not None:
            if self.fixed_start.dim() == 2:
                return self.fixed_start[which]
            return self.fixed_start.expand(count, self.num_agents)
        m = self.graph.num_waypoints
        return torch.rand(count, m, generator=self.rng).argsort(-1)[:, : self.num_agents]

    def slot_metrics(self, waypoint: torch.Tensor, slot: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """(metrics, per-agent reward ``[B, N]``) of UAVs at ``waypoint`` ``[B, N]`` during
        ``slot`` ``[B]``; the fading is drawn here, once per link."""
        gains = self.slot_gains(waypoint, slot)
        fading = self.draw_fading(gains.shape) if self.channel.fading != "none" else None
        return self.metrics_of_links(gains, fading, self.scenario.priority, self.weights)

    def slot_gains(self, waypoint: torch.Tensor, slot: torch.Tensor) -> torch.Tensor:
        """The mean link gains ``[B, N, K]`` of UAVs at ``waypoint`` during ``slot``."""
        snapshot = self.snapshot(slot)
        return self.table.gains(waypoint, snapshot if self.table.num_snapshots > 1 else 0)

    def metrics_of_links(self, gains: torch.Tensor, fading: torch.Tensor | None, priority: torch.Tensor,
                         weights: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """(metrics, per-agent reward ``[B, N]``) of one slot's links: ``gains`` and ``fading``
        ``[B, N, K]``, the users' ``priority`` and utility ``weights`` ``[K]`` (or each row's
        own, ``[B, K]``: a stack of scenarios, ``rl_uav.envs.runs``)."""
        up = uplink_from_gains(gains, self.channel, fading, self.physics_blocks)
        metrics = uplink_metrics(up.rate_bps, up.outage, priority, weights, with_jain=False)
        utility = metrics["utility"]
        if self.reward_channel == "mean" and fading is not None:  # the reward on the mean channel
            fading = None
            utility = weighted_utility_mbps(uplink_from_gains(gains, self.channel, blocks=self.physics_blocks).rate_bps, weights)
        if self.reward_mode == "global":
            return metrics, utility.unsqueeze(-1).expand(-1, self.num_agents).clone()
        return metrics, utility.unsqueeze(-1) - self.utility_without_each(gains, fading, weights)

    def draw_fading(self, shape: torch.Size) -> torch.Tensor:
        """One slot's fading draw ``shape`` (``[B, ...]``) from the env's stream (a batch of
        independent runs, ``rl_uav.envs.runs``, draws each run's rows from its own)."""
        return rayleigh_fading(shape, self.rng)

    def utility_without_each(self, gains: torch.Tensor, fading: torch.Tensor | None, weights: torch.Tensor) -> torch.Tensor:
        """T of the deployment without UAV n, for every n, ``[B, N]`` (same links, same fading)."""
        if self.num_agents == 1:  # nobody left to serve anyone
            return gains.new_zeros(gains.shape[0], 1)
        others = gains[:, self._others]  # [B, N, N-1, K]
        fading = None if fading is None else fading[:, self._others]
        up = uplink_from_gains(others, self.channel, fading, self.physics_blocks)
        return weighted_utility_mbps(up.rate_bps, weights if weights.dim() == 1 else weights.unsqueeze(-2))

    def _observation(self, info: dict) -> TensorDict:
        b, n = self._waypoint.shape
        wp = self._waypoint
        mask = self.at_waypoints("mask", wp)
        # keep the action spec's mask current, so rand_action() only draws legal moves
        self.action_spec["agents", "action"].update_mask(mask)
        position = self.at_waypoints("position", wp)
        slot = self._slot.view(b, 1, 1).expand(b, n, 1)
        agents = TensorDict(
            {
                "waypoint": wp.clone(),
                "position": position,
                "slot": slot.clone(),
                "neighbours": self.at_waypoints("neighbours", wp),
                "action_mask": mask,
                "observation": flat_observation(position, slot, self.horizon, mask),
            },
            batch_size=(b, n),
        )
        if self.user_features:
            seen, users = self.user_observation(wp, self._slot)
            agents.update(seen)
            info = {**info, "users": users}
        return TensorDict({"agents": agents, **info}, batch_size=(b,))

    def user_observation(self, wp: torch.Tensor, slot: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """What a learner that sees the users observes at waypoints ``wp`` ``[B, N]`` in slots
        ``slot`` ``[B]``: the agents' keys (each UAV's and each of its moves' mean-channel gain to
        every user, the moves' positions) and the users ``[B, K, 3]`` (position, tier)."""
        b = wp.shape[0]
        snapshot = self.snapshot(slot)  # [B]
        users = (self._users if self.resample else self.scenario.users[snapshot]) / self.scenario.cfg.area_m  # [B, K, 2]
        # gathered straight from the [S, M, K] table: the [B, M, K] slice of every waypoint
        # would copy B x M x K floats per step (72 MB at N = 10) to read B x N x (1 + D) x K
        snap = snapshot.view(b, 1)
        nb = self.graph.neighbours[wp]  # [B, N, D]
        seen = {
            "user_gain_db": -self.model_table.loss_db[snap, wp],  # [B, N, K]
            "neighbour_position": self.norm_xy[nb],
            "neighbour_gain_db": -self.model_table.loss_db[snap.unsqueeze(-1), nb],  # [B, N, D, K]
        }
        tier = self.scenario.priority.to(users.dtype).expand(b, -1).unsqueeze(-1)
        return seen, torch.cat([users, tier], -1)


def flat_observation(position: torch.Tensor, slot: torch.Tensor, horizon: int, mask: torch.Tensor) -> torch.Tensor:
    """``("agents", "observation")`` ``[..., D + 3]``: position x, y (2), slot / horizon (1),
    the action mask as 0./1. (D). The layout is part of the env's contract (MLP policies and
    the MAPPO/IPPO learners read it by position): append new fields, never reorder."""
    return torch.cat([position.float(), slot.float() / horizon, mask.float()], -1)


def masked(env: EnvBase) -> EnvBase:
    """``env`` (a GraphEnv or a batch of them) with TorchRL's ``ActionMask`` transform,
    so the wrapper's own action spec, and random actions drawn from it, follow the mask.
    Not needed to run a wrapper (an illegal move hovers, see the module's docstring); it
    keeps random policies on the mask, so ``illegal_moves`` stays 0."""
    from torchrl.envs import ActionMask, TransformedEnv

    return TransformedEnv(env, ActionMask(action_key=("agents", "action"), mask_key=("agents", "action_mask")))
