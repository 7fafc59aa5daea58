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
    ("agents", "action")        long [B, N]     chosen neighbour index
    ("agents", "reward")        float [B, N, 1] the shared reward
    "total_mbps", "priority_mbps", "outage_fraction", "utility"   float [B, 1]
    "per_user_mbps"             float [B, K]
With ``user_features=True`` (for learners that see the users; off for tabular IQL):
    ("agents", "user_gain_db")  float [B, N, K] mean-channel gain [dB] from the UAV's
                                current waypoint to every user (the gain table: no new physics;
                                in a city the statistical sigmoid's, never the city's)
    ("agents", "neighbour_position")  float [B, N, D, 2] each move's waypoint / area
    ("agents", "neighbour_gain_db")   float [B, N, D, K] the same gains from each move's waypoint
    "users"                     float [B, K, 3] user x / area, y / area, tier (1 = priority)
With a ``teacher`` (training only: ``algo.teacher``; see ``rl_uav.planners.teacher``):
    ("agents", "teacher_moves") bool [B, N, D]  the moves the teacher would make in this state (its ties)
    ("agents", "teacher_target") long [B, N]    the waypoint the teacher flies each UAV to from here

Masks. The action spec's mask is kept current, so ``rand_action`` is legal on this
env itself; wrappers (``TransformedEnv``, ``SerialEnv``, ``ParallelEnv``) and a
``Collector``'s default random policy hold copies of the spec that never see it:
wrap them with :func:`masked` (TorchRL's ``ActionMask``), or use a policy that reads
``("agents", "action_mask")`` (every rl_uav learner does).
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
from rl_uav.errors import ConfigError, check_choice
from rl_uav.physics.channel import city_of

INFO_KEYS = ("total_mbps", "priority_mbps", "outage_fraction", "utility")
REWARDS = ("global", "difference")
REWARD_CHANNELS = ("faded", "mean")


class GraphEnv(EnvBase):
    batch_locked = True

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
        teacher=None,
    ):
        check_choice("algo.reward", reward, REWARDS)
        check_choice("algo.reward_channel", reward_channel, REWARD_CHANNELS)
        self.reward_channel = reward_channel
        super().__init__(batch_size=torch.Size([batch_size]), device="cpu")
        self.reward_mode = reward
        self.user_features = user_features
        self.graph, self.scenario, self.channel = graph, scenario, channel
        self.num_agents = scenario.cfg.num_uavs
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
        # the teacher's deployment per environment, drawn with its layout (static users: one for all)
        self.teacher = teacher
        if teacher is not None and scenario.num_snapshots > 1:
            raise ConfigError("algo.teacher", f"is {teacher.name}, which holds one deployment per episode: it needs static users (scenario.mobility=static)")
        self.weights = tier_weights(scenario.priority, channel)
        self.norm_xy = graph.waypoints / scenario.cfg.area_m
        self._agent_ids = torch.arange(self.num_agents)
        n = self.num_agents
        # row n: the other UAVs' ids, for the deployment "without UAV n" [N, N-1]
        self._others = torch.arange(n).expand(n, n)[~torch.eye(n, dtype=torch.bool)].view(n, n - 1)
        self._set_seed(seed)

        b, n = batch_size, self.num_agents
        agents = (b, n)
        self.observation_spec = Composite(
            agents=Composite(
                waypoint=Categorical(m, shape=agents, dtype=torch.long),
                position=Bounded(0.0, 1.0, shape=(*agents, 2)),
                slot=Bounded(0, self.horizon, shape=(*agents, 1), dtype=torch.long),
                neighbours=Bounded(0, m - 1, shape=(*agents, d), dtype=torch.long),
                action_mask=Categorical(2, shape=(*agents, d), dtype=torch.bool),
                **(
                    {"user_gain_db": Unbounded(shape=(*agents, k)), "neighbour_position": Bounded(0.0, 1.0, shape=(*agents, d, 2)),
                     "neighbour_gain_db": Unbounded(shape=(*agents, d, k))}
                    if user_features else {}
                ),
                **({"teacher_moves": Categorical(2, shape=(*agents, d), dtype=torch.bool), "teacher_target": Categorical(m, shape=agents, dtype=torch.long)}
                   if teacher is not None else {}),
                shape=agents,
            ),
            **({"users": Unbounded(shape=(b, k, 3))} if user_features else {}),
            **{key: Unbounded(shape=(b, 1)) for key in INFO_KEYS},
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
            shape=(b,),
        )
        self._waypoint = torch.zeros(b, n, dtype=torch.long)
        self._slot = torch.zeros(b, dtype=torch.long)
        if teacher is not None:
            self._teacher_deployment = teacher.deployments(self.model_table, torch.zeros(1, dtype=torch.long), self.weights).expand(b, n).clone()
            self._teacher_targets = self._teacher_deployment.clone()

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
            if self.teacher is not None:  # snapshot b of the table is environment b's layout
                self._teacher_deployment[which] = self.teacher.deployments(self.model_table, which.nonzero().squeeze(-1), self.weights)
        if self.teacher is not None:
            self._teacher_targets[which] = self.teacher.targets(self._waypoint[which], self._teacher_deployment[which])
        zeros = torch.zeros(b, 1)
        info = {key: zeros for key in INFO_KEYS}
        info["per_user_mbps"] = torch.zeros(b, self.scenario.num_users)
        return self._observation(info)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(("agents", "action"))
        legal = self.graph.mask[self._waypoint].gather(-1, action.unsqueeze(-1)).squeeze(-1)
        if not bool(legal.all()):
            raise ValueError("GraphEnv: an action outside ('agents', 'action_mask') was taken")
        self._waypoint = self.graph.neighbours[self._waypoint].gather(-1, action.unsqueeze(-1)).squeeze(-1)
        self._slot = self._slot + 1
        metrics, reward = self.slot_metrics(self._waypoint, self._slot)
        info = {key: metrics[key].unsqueeze(-1) for key in INFO_KEYS}
        info["per_user_mbps"] = metrics["per_user_mbps"]
        out = self._observation(info)
        out.set(("agents", "reward"), reward.unsqueeze(-1))
        done = (self._slot >= self.horizon).unsqueeze(-1)
        out.set("done", done)
        # the horizon is a time limit, not a terminal state: an observation without
        # the slot cannot tell how close it is, so learners bootstrap past it
        out.set("terminated", torch.zeros_like(done))
        out.set("truncated", done.clone())
        return out

    # -- pieces --------------------------------------------------------------------
    def gain_tables(self, users: torch.Tensor) -> tuple[CandidateGainTable, CandidateGainTable]:
        """(the true channel's table: rewards and metrics; the statistical model's: what the
        user features and the teacher see). Without a city they are one table; in a city
        (``channel.los_model=city``) a learner's observations never carry the city."""
        true = CandidateGainTable(self.graph.waypoints, users, self.scenario.cfg.altitude_m, self.channel, self.city)
        if self.city is None:
            return true, true
        return true, CandidateGainTable(self.graph.waypoints, users, self.scenario.cfg.altitude_m, self.channel)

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
        snapshot = self.snapshot(slot)
        gains = self.table.gains(waypoint, snapshot if self.table.num_snapshots > 1 else 0)  # [B, N, K]
        fading = None
        if self.channel.fading != "none":
            fading = rayleigh_fading(gains.shape, self.rng)
        up = uplink_from_gains(gains, self.channel, fading)
        metrics = uplink_metrics(up.rate_bps, up.outage, self.scenario.priority, self.weights, with_jain=False)
        utility = metrics["utility"]
        if self.reward_channel == "mean" and fading is not None:  # the reward on the mean channel
            fading = None
            utility = weighted_utility_mbps(uplink_from_gains(gains, self.channel).rate_bps, self.weights)
        if self.reward_mode == "global":
            return metrics, utility.unsqueeze(-1).expand(-1, self.num_agents).clone()
        return metrics, utility.unsqueeze(-1) - self.utility_without_each(gains, fading)

    def utility_without_each(self, gains: torch.Tensor, fading: torch.Tensor | None) -> torch.Tensor:
        """T of the deployment without UAV n, for every n, ``[B, N]`` (same links, same fading)."""
        if self.num_agents == 1:  # nobody left to serve anyone
            return gains.new_zeros(gains.shape[0], 1)
        others = gains[:, self._others]  # [B, N, N-1, K]
        fading = None if fading is None else fading[:, self._others]
        up = uplink_from_gains(others, self.channel, fading)
        return weighted_utility_mbps(up.rate_bps, self.weights)

    def _observation(self, info: dict) -> TensorDict:
        b, n = self._waypoint.shape
        wp = self._waypoint
        mask = self.graph.mask[wp]
        # keep the action spec's mask current, so rand_action() only draws legal moves
        self.action_spec["agents", "action"].update_mask(mask)
        agents = TensorDict(
            {
                "waypoint": wp.clone(),
                "position": self.norm_xy[wp],
                "slot": self._slot.view(b, 1, 1).expand(b, n, 1).clone(),
                "neighbours": self.graph.neighbours[wp],
                "action_mask": mask,
            },
            batch_size=(b, n),
        )
        if self.user_features:
            snapshot = self.snapshot(self._slot)  # [B]
            users = (self._users if self.resample else self.scenario.users[snapshot]) / self.scenario.cfg.area_m  # [B, K, 2]
            # gathered straight from the [S, M, K] table: the [B, M, K] slice of every waypoint
            # would copy B x M x K floats per step (72 MB at N = 10) to read B x N x (1 + D) x K
            snap = snapshot.view(b, 1)
            agents["user_gain_db"] = -self.model_table.loss_db[snap, wp]  # [B, N, K]
            nb = self.graph.neighbours[wp]  # [B, N, D]
            agents["neighbour_position"] = self.norm_xy[nb]
            agents["neighbour_gain_db"] = -self.model_table.loss_db[snap.unsqueeze(-1), nb]  # [B, N, D, K]
            tier = self.scenario.priority.to(users.dtype).expand(b, -1).unsqueeze(-1)
            info = {**info, "users": torch.cat([users, tier], -1)}
        if self.teacher is not None:
            agents["teacher_moves"] = self.teacher.moves(wp, self._teacher_targets)
            agents["teacher_target"] = self.teacher.assigned(wp, self._teacher_targets)
        return TensorDict({"agents": agents, **info}, batch_size=(b,))


def masked(env: EnvBase) -> EnvBase:
    """``env`` (a GraphEnv or a batch of them) with TorchRL's ``ActionMask`` transform,
    so the wrapper's own action spec, and random actions drawn from it, follow the mask."""
    from torchrl.envs import ActionMask, TransformedEnv

    return TransformedEnv(env, ActionMask(action_key=("agents", "action"), mask_key=("agents", "action_mask")))
