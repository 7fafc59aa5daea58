"""The generalist: ``gnn_ac`` trained once for any user layout (``scenario.resample=episode``).

It extends the per-layout baseline (:mod:`rl_uav.learners.gnn_ac`) with three options, all
off by default, so that with its defaults it *is* the baseline:

* **Global view** (``algo.global_view``): a map of every waypoint of the graph, what it sees of
  the users by attention on distance, with the fraction of users and of priority users within
  0.1, 0.2 and 0.3 of the area's side (attention pools a mean and cannot count). Each UAV
  attends over the map twice, the second time also reading how much the other UAVs attend to
  each waypoint; the embedding of what it attends to joins the UAV's, and every move also gets
  its progress towards those waypoints. Without it a UAV sees only the waypoints it is at or can
  reach in one slot, so it cannot tell where on an unseen layout it should head.
* **Teacher** (``algo.teacher=static_best``, training only): kickstarting (Schmitt et al. 2018).
  Every state of the learner's own episodes is labelled with the planner's move
  (:class:`rl_uav.envs.transforms.TeacherLabels`: DAgger's labels, the state the student's), and
  the loss (:class:`KickstartPPOLoss`) adds the policy's cross-entropy to them, weighted
  ``teacher_coef`` at first and falling linearly to 0 at ``teacher_episodes``; then PPO alone.
  ``teacher_epochs`` more passes of the cross-entropy alone per batch (actor only) while it weighs.
* **Deployment** (``algo.action=deployment``): the actor picks the fleet's deployment from the
  users alone, one waypoint after another, each pick seeing those before it
  (:mod:`rl_uav.learners.deployment`); the picks are assigned to the UAVs by fewest hops and flown
  there. PPO's ratio is taken per pick; the GNN is then the critic's only. Its teacher's label is
  the planner's deployment, also taught in teacher-forced passes on layouts replayed from all
  training so far (``teacher_replay``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.objectives import ClipPPOLoss

from rl_uav.errors import ConfigError, check_choice, check_range
from rl_uav.learners.base import EnvInfo
from rl_uav.learners.deployment import AssignPicks, DeploymentHead, FlyTowards, SampleDeployment, deployment_cross_entropy, teacher_forced
from rl_uav.learners.features import distinct_rows
from rl_uav.learners.gnn_ac import GNNAC, GNNACConfig, GNNInputs, UAVUserGNN, first_of_each, mlp, ppo_loss_options

TEACHERS = ("none", "static_best")  # rl_uav.planners.teacher; the labels: rl_uav.envs.transforms.TeacherLabels
ACTIONS = ("move", "deployment")


@dataclass
class GeneralistConfig(GNNACConfig):
    # a global view of the layout: a map of every waypoint of the graph (how many users, and priority
    # users, lie within 0.1, 0.2 and 0.3 of the area's side of it, and what it sees of them by attention on distance).
    # Every UAV attends over the map, twice (the second time also reading where the others attend),
    # to pick where to head; the embedding of what it picked joins the UAV's, and every move is also
    # scored by how much closer it brings the UAV to the waypoints it attends to. Without it a UAV
    # sees only the waypoints it is at or can reach in one slot
    global_view: bool = False
    # kickstarting from a planner (training only): every state of the learner's own episodes is
    # labelled with the teacher's move (DAgger's labels), and the loss adds the cross-entropy of the
    # policy to it, weighted teacher_coef at first and falling linearly to 0 at teacher_episodes, after
    # which PPO alone trains. static_best: the flight to the best static deployment of the episode's
    # users (rl_uav.planners.teacher), which knows the channel
    teacher: str = "none"
    teacher_coef: float = 1.0
    teacher_episodes: int = 2500
    # DAgger passes: after PPO's epochs, this many more passes of the cross-entropy alone over
    # the batch's labelled states (actor only), while the teacher's weight is above 0
    teacher_epochs: int = 0
    # with algo.action=deployment: the teacher-forced passes (algo.teacher_epochs) draw their rows from
    # the last teacher_replay labelled layouts of training (each layout's users with the teacher's
    # deployment, which does not depend on the policy), teacher_replay_batch at a time, instead of the
    # batch's own few layouts; as many steps per pass as the batch has minibatches. 0: the batch's own
    teacher_replay: int = 0
    teacher_replay_batch: int = 64
    # move: the actor picks each UAV's next waypoint among its legal moves. deployment: it picks the
    # fleet's deployment, N waypoints one after another, each pick seeing the ones before
    # (rl_uav.learners.deployment), from the users alone; the picks are assigned to the UAVs by fewest
    # hops and flown there. A teacher's label is then its deployment, as a set
    action: str = "move"
    # with algo.action=deployment: the transformer layers over the waypoints of the deployment's encoder
    deployment_layers: int = 3
    added_fields: ClassVar[tuple[str, ...]] = (*GNNACConfig.added_fields, "global_view", "teacher", "teacher_coef", "teacher_episodes",
                                               "teacher_epochs", "action", "deployment_layers", "teacher_replay", "teacher_replay_batch")
    # options that measured no lift, removed (docs/findings/generalist_dropped_options.md): a checkpoint
    # that holds one at this value is of a run that today's code repeats
    removed_fields: ClassVar[dict[str, object]] = {"teacher_assignment": "slot", "teacher_goal_coef": 0.0, "map_layers": 0,
                                                   "deployment_marginal": False}

    def validate(self, prefix: str = "algo") -> GeneralistConfig:
        super().validate(prefix)
        check_choice(f"{prefix}.teacher", self.teacher, list(TEACHERS))
        check_range(f"{prefix}.teacher_coef", self.teacher_coef, 0, 100)
        check_range(f"{prefix}.teacher_episodes", self.teacher_episodes, 1, 10**9)
        check_range(f"{prefix}.teacher_epochs", self.teacher_epochs, 0, 1000)
        check_range(f"{prefix}.teacher_replay", self.teacher_replay, 0, 10**7)
        check_range(f"{prefix}.teacher_replay_batch", self.teacher_replay_batch, 1, 10**6)
        if self.teacher_replay > 0 and (self.action != "deployment" or self.teacher == "none" or self.teacher_epochs == 0):
            raise ConfigError(f"{prefix}.teacher_replay", "is above 0, which replays labelled layouts in the teacher-forced passes: it needs algo.action=deployment, "
                              "a teacher (algo.teacher) and algo.teacher_epochs above 0")
        check_choice(f"{prefix}.action", self.action, list(ACTIONS))
        check_range(f"{prefix}.deployment_layers", self.deployment_layers, 1, 16)
        return self


MAP_RADII = (0.1, 0.2, 0.3)  # algo.global_view: the map counts the users within each of these (x the area's side) of a waypoint


def users_near(dist: torch.Tensor, priority: torch.Tensor) -> torch.Tensor:
    """The fraction of users, then of users that are priority users, within each radius of
    ``MAP_RADII`` of each waypoint: ``[U, M, 2 x radii]`` from distances ``dist`` [U, M, K] and the
    tier ``priority`` [U, K] (1 = priority)."""
    near = [(dist <= r).float() for r in MAP_RADII]
    return torch.stack([x.mean(-1) for x in near] + [(x * priority.unsqueeze(1)).mean(-1) for x in near], -1)


def progress_towards(attention, position, nb_position, map_position) -> torch.Tensor:
    """How much closer each move brings a UAV to the waypoints it attends to ``[B, N, D]``: the
    attention-weighted drop in distance, in units of the UAV's longest move (1: a longest move
    straight at them; hover: 0). ``attention`` [B, N, M] over ``map_position`` [M, 2]."""
    from_me = (position.unsqueeze(2) - map_position).norm(dim=-1)  # [B, N, M]
    from_move = (nb_position.unsqueeze(-2) - map_position).norm(dim=-1)  # [B, N, D, M]
    step = (nb_position - position.unsqueeze(2)).norm(dim=-1).amax(-1, keepdim=True).clamp_min(1e-6)  # [B, N, 1]
    return ((from_me.unsqueeze(2) - from_move) * attention.unsqueeze(2)).sum(-1) / step


class MapUAVUserGNN(UAVUserGNN):
    """:class:`UAVUserGNN` with the global view: every UAV also attends over a map of every waypoint
    of the graph (``map_position`` [M, 2]) to decide where to head."""

    def __init__(self, hidden: int, horizon: int, num_waypoints: int, agent_ids: int = 0, coverage: bool = False,
                 map_position: torch.Tensor | None = None):
        super().__init__(hidden, horizon, num_waypoints, agent_ids, coverage)
        h = hidden
        self.register_buffer("map_position", map_position.clone().float())
        self.map_in = mlp(2 + 2 * len(MAP_RADII), h, h)  # position, the fraction of users (and priority users) near it
        self.map_score, self.map_value = nn.Linear(1, 1), nn.Linear(1, h)  # the distance as link feature
        self.map_norm = nn.LayerNorm(h)
        self.goal_q, self.goal_k, self.goal_v = nn.Linear(h, h), nn.Linear(h, h), nn.Linear(h, h)
        self.goal_edge = nn.Linear(3, 1)  # [distance from me, from the nearest other UAV, the others' attention]
        self.goal_out = nn.Linear(h, h)
        self.goal_move = nn.Linear(1, h, bias=False)  # a move's progress towards where the UAV attends

    def map_views(self, keys, values, users):
        """What every waypoint of the graph sees of each distinct snapshot of users ``[U, M, H]``.

        Attention pools a mean, which cannot count, so the map's input also holds counts: the
        fraction of users, and of priority users, within each radius of ``MAP_RADII``."""
        xy = self.map_position  # [M, 2]
        dist = (xy.view(1, -1, 1, 2) - users[:, None, :, :2]).norm(dim=-1)  # [U, M, K]
        emb = self.map_in(torch.cat([xy.expand(users.shape[0], -1, -1), users_near(dist, users[..., 2])], -1))  # [U, M, H]
        score = torch.bmm(self.query_w(emb), keys.transpose(1, 2)) * self.scale + dist * self.map_score.weight[0, 0] + self.map_score.bias[0]
        w = torch.softmax(score, -1)
        seen = torch.bmm(w, values) + self.map_value((w * dist).sum(-1, keepdim=True))
        return self.map_norm(emb + seen)

    def heading(self, uav, x: GNNInputs, keys, values, distinct, snap):
        """Where each UAV heads: its embedding plus that of the map it attends to, and each move's
        progress towards it (embedded) when ``x`` has moves. Two rounds of attention: the second also
        reads how much the other UAVs attend to each waypoint, so the UAVs can share the map out."""
        views = self.map_views(keys, values, distinct)
        attention = self.goal_attention(uav, self.map_distances(x.position), snap, views)
        goal = self.goal_out(torch.bmm(attention, self.goal_v(views)[snap]))
        if x.neighbours is None:
            return uav + goal, None
        progress = progress_towards(attention, x.position, x.nb_position, self.map_position)
        return uav + goal, self.goal_move(progress.unsqueeze(-1))

    def goal_attention(self, uav, distances, snap, views):
        """Each UAV's attention over the map ``[B, N, M]`` (:meth:`heading`'s two rounds), from its
        :meth:`map_distances`."""
        from_me, from_others = distances
        k = self.goal_k(views)[snap]  # [B, M, H]
        score = torch.bmm(self.goal_q(uav), k.transpose(1, 2)) * self.scale  # [B, N, M]
        w_e = self.goal_edge.weight[0]
        score = score + from_me * w_e[0] + from_others * w_e[1] + self.goal_edge.bias[0]
        attention = torch.softmax(score, -1)
        others_attention = attention.sum(1, keepdim=True) - attention  # on each waypoint, by the other UAVs
        return torch.softmax(score + others_attention * w_e[2], -1)

    def map_distances(self, position):
        """(each UAV's distance to every waypoint of the map, the nearest other UAV's) ``[B, N, M]`` each."""
        b, n, _ = position.shape
        from_me = (position.unsqueeze(2) - self.map_position).norm(dim=-1)  # [B, N, M]
        if n == 1:  # no others: every waypoint is farther from them than the unit square's diagonal
            return from_me, torch.full_like(from_me, 2.0)
        others = ~torch.eye(n, dtype=torch.bool, device=position.device)
        pair = from_me.unsqueeze(1).expand(b, n, n, -1)  # [B, i, j, M]: UAV j's distance
        return from_me, pair.masked_fill(~others.view(1, n, n, 1), float("inf")).amin(2)


def move_cross_entropy(logits: torch.Tensor, mask: torch.Tensor, teacher: torch.Tensor) -> tuple[torch.Tensor, float]:
    """(the policy's mean cross-entropy to the teacher's moves, the share of UAVs whose greedy move is
    one of them), from the logits over each UAV's moves ``[R, N, D]``, the legal ones ``mask`` and the
    teacher's ``teacher`` [R, N, D] (bool). The label is a set of equally good moves (on the grid
    several often bring a UAV one hop closer), so the loss is -log of the probability of the set."""
    logits = logits.masked_fill(~mask, float("-inf"))
    log_p = logits.log_softmax(-1)
    cross_entropy = -log_p.masked_fill(~teacher, float("-inf")).logsumexp(-1).mean()
    agreement = float(teacher.gather(-1, logits.argmax(-1, keepdim=True)).float().mean())
    return cross_entropy, agreement


class KickstartPPOLoss(ClipPPOLoss):
    """``ClipPPOLoss`` plus the cross-entropy of the policy to a teacher's labels (kickstarting),
    ``loss_teacher`` = ``teacher_weight`` x the cross-entropy, on the logits of PPO's own pass
    through the actor: the teacher's term costs no second pass.

    ``deployment``: the actor's logits are over the map for each pick of the fleet's deployment and
    the label is the teacher's deployment (``("agents", "teacher_target")``); else over each UAV's
    moves, and the label is the set of the teacher's moves (``("agents", "teacher_moves")``).
    ``teacher_weight`` is the learner's schedule; at 0 the loss is ``ClipPPOLoss``'s alone."""

    def __init__(self, actor, critic, *, logits_key, deployment: bool, teacher_weight: float, **ppo_options):
        super().__init__(actor, critic, **ppo_options)
        self.logits_key, self.deployment, self.teacher_weight = logits_key, deployment, teacher_weight
        self.label_key = ("agents", "teacher_target") if deployment else ("agents", "teacher_moves")
        self._policy_pass = None

    def _log_weight(self, tensordict, adv_shape):
        out = super()._log_weight(tensordict, adv_shape)
        # the loss's own copy of the minibatch, which the actor's pass has just written its logits
        # into: forward reads them before it returns (nothing is kept past the call)
        self._policy_pass = tensordict
        return out

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        out = super().forward(tensordict)
        policy_pass, self._policy_pass = self._policy_pass, None
        if self.teacher_weight > 0:
            cross_entropy, agreement = self.teacher_term(policy_pass, policy_pass.get(self.logits_key))
            out.set("loss_teacher", self.teacher_weight * cross_entropy)
            out.set("teacher_cross_entropy", cross_entropy.detach())
            out.set("teacher_agreement", torch.tensor(agreement))
        return out

    def teacher_term(self, labelled: TensorDictBase, logits: torch.Tensor) -> tuple[torch.Tensor, float]:
        """(the mean cross-entropy of the policy's ``logits`` to the labels of ``labelled``, the share of
        greedy choices that are the teacher's)."""
        if self.deployment:
            return deployment_cross_entropy(logits, labelled.get(self.tensor_keys.action), labelled.get(self.label_key))
        return move_cross_entropy(logits, labelled.get(("agents", "action_mask")), labelled.get(self.label_key))


class GeneralistGNNAC(GNNAC):
    """``gnn_ac`` with the generalist's options (see the module's docstring); with their defaults, :class:`GNNAC`."""

    config_class = GeneralistConfig

    def __init__(self, cfg: GeneralistConfig, info: EnvInfo, seed: int):
        self.deploying = cfg.action == "deployment"
        if cfg.global_view and info.waypoint_position is None:
            raise ConfigError("algo.global_view", "is true, but this environment gives no waypoint positions for the map")
        if self.deploying and info.neighbours is None:
            raise ConfigError("algo.action", "is deployment, but this environment gives no neighbour table to find paths on")
        if self.deploying and info.waypoint_position is None:
            raise ConfigError("algo.action", "is deployment, but this environment gives no waypoint positions to pick from")
        if self.deploying:  # the actor's output: logits over the map for each pick of the fleet's deployment
            self.logits_key, self.action_key = ("agents", "deployment_logits"), ("agents", "deployment_pick")
        super().__init__(cfg, info, seed)
        self.layouts = None  # algo.teacher_replay: the labelled layouts the teacher-forced passes draw from
        if cfg.teacher_replay > 0:
            from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
            from torchrl.data.replay_buffers import RandomSampler

            self.layouts = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.teacher_replay), sampler=RandomSampler(),
                                                  batch_size=cfg.teacher_replay_batch, generator=self.rng)

    def gnn(self, agent_id: bool) -> UAVUserGNN:
        c, info = self.cfg, self.info
        if not c.global_view:
            return super().gnn(agent_id)
        return MapUAVUserGNN(c.hidden, info.horizon, info.num_waypoints, info.num_agents if agent_id else 0, c.coverage, info.waypoint_position)

    def actor_head(self) -> nn.Module:
        if self.deploying:  # the users alone decide the deployment: no GNN in the actor
            return DeploymentHead(self.info.waypoint_position, self.cfg.hidden, self.cfg.deployment_layers)
        return super().actor_head()

    def actor_in_keys(self) -> list:
        # PPO's pass scores the stored picks, each given those before it
        return ["users", self.action_key] if self.deploying else super().actor_in_keys()

    def policies(self) -> tuple[TensorDictModuleBase, TensorDictModuleBase, TensorDictModuleBase]:
        if not self.deploying:
            return super().policies()
        from torchrl.modules import ProbabilisticActor

        info = self.info
        actor = ProbabilisticActor(
            self.actor_net, in_keys={"logits": self.logits_key}, out_keys=[self.action_key], distribution_class=torch.distributions.Categorical,
            return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
        )
        # collection samples the picks in sequence, which ProbabilisticActor cannot
        head = self.actor_net.module
        fly = TensorDictSequential(AssignPicks(info.hops), FlyTowards(info.hops, info.waypoint_position))
        return (actor, TensorDictSequential(SampleDeployment(head, info.num_agents, greedy=False), fly),
                TensorDictSequential(SampleDeployment(head, info.num_agents, greedy=True), fly))

    def ppo_loss(self):
        c = self.cfg
        if c.teacher == "none":
            return super().ppo_loss()
        return KickstartPPOLoss(self.actor, self.critic, logits_key=self.logits_key, deployment=self.deploying, teacher_weight=c.teacher_coef,
                                **ppo_loss_options(c))

    @property
    def teaching(self) -> bool:
        return self.cfg.teacher != "none" and self.loss.teacher_weight > 0

    def loss_keys(self) -> list:
        return [*super().loss_keys(), *([self.loss.label_key] if self.teaching else [])]

    def env_options(self) -> dict:
        return {**super().env_options(), "teacher": None if self.cfg.teacher == "none" else self.cfg.teacher}

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        scalars = super().set_progress(episodes_done)
        c = self.cfg
        if c.teacher == "none":
            return scalars
        self.loss.teacher_weight = c.teacher_coef * max(0.0, 1.0 - episodes_done / c.teacher_episodes)
        return {**scalars, "teacher_weight": self.loss.teacher_weight}

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """PPO with the teacher's term on B whole episodes ``[B, T]``, then the teacher's own passes."""
        batch = self.gae(batch.to(self.device))
        flat = batch.select(*self.loss_keys()).reshape(-1)
        stats = self.ppo_epochs(flat)
        if self.teaching:
            self.teacher_passes(flat)
        return stats

    def teacher_passes(self, flat: TensorDictBase) -> None:
        """DAgger: ``algo.teacher_epochs`` passes of the teacher's cross-entropy alone (the actor's
        parameters only move: the critic's gradient is none), over the batch's rows ``flat``, or, with
        the replay, over as many draws of labelled layouts of all training so far."""
        c = self.cfg
        if self.layouts is not None:
            self.remember_layouts(flat)
        steps_per_pass = -(-flat.shape[0] // c.minibatch_size)
        for _ in range(c.teacher_epochs):
            if self.layouts is not None:  # fresh layouts of all training so far, as many steps as a pass over the batch
                draws = (self.layouts.sample().to(self.device) for _ in range(steps_per_pass))
            else:
                draws = self.minibatches(flat)
            for mb in draws:
                if self.deploying:  # the teacher's own deployment as the picks made so far (teacher forcing)
                    mb.set(self.action_key, teacher_forced(mb.get(("agents", "teacher_target")), self.rng))
                cross_entropy, _ = self.loss.teacher_term(mb, self.actor_net(mb.select(*self.actor_net.in_keys))[self.logits_key])
                self.optimiser.zero_grad()
                (self.loss.teacher_weight * cross_entropy).backward()
                torch.nn.utils.clip_grad_norm_(self.actor_params, c.grad_clip)
                self.optimiser.step()

    def remember_layouts(self, flat: TensorDictBase) -> None:
        """Adds one row of each distinct layout of the batch's rows ``flat``, its users with the
        teacher's deployment, to the layouts the teacher-forced passes draw from (algo.teacher_replay)."""
        distinct, inverse = distinct_rows(flat.get("users"))
        first = first_of_each(inverse, distinct.shape[0])
        self.layouts.extend(flat[first].select("users", ("agents", "teacher_target")).cpu())

    def state_dict(self) -> dict:
        state = super().state_dict()
        if self.layouts is not None:
            state["teacher_replay"] = self.layouts.state_dict()
        return state

    training_only_state = ("teacher_replay",)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        if self.layouts is not None and "teacher_replay" in state:  # (left out when the run is only scored again)
            self.layouts.load_state_dict(state["teacher_replay"])
            self.layouts.set_rng(self.rng)  # the buffer restores a generator of its own: draw from the learner's again
