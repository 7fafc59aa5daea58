"""GVis&Comm-style actor-critic: a graph neural network over UAV, waypoint and user nodes, PPO.

The original GVis&Comm (Zhang et al., IEEE TWC 2022) is value-based (a DRQN over a
heterogeneous GAT); the RA-QAGC paper calls it actor-critic and we follow the paper.

The graph of one slot: N UAV nodes, the waypoints they are at or may move to, and K
user nodes. Every edge to a user carries the mean-channel gain in dB and the distance.

* **Users** are embedded once per distinct snapshot of users in the batch (a PPO
  minibatch of static users holds one snapshot, so the user tower runs once, not once
  per row) and give every edge its key and value.
* **Waypoints**: what a waypoint sees of the users, by attention from the waypoint
  (its position, its gains and distances to every user). It does not depend on who
  is looking, so it is computed once per distinct (snapshot, waypoint) of the batch
  and gathered: the per-link work is a few hundred waypoints x K, not B x N x D x K.
* **Coverage** (``algo.coverage``, off by default): every link also carries how far the
  waypoint's gain to the user is above the best gain any other UAV has to that user now
  (read from the others' observed gains: the communication of GVis&Comm). A view then
  depends on who looks, so it is computed per UAV and waypoint, not shared.
* **Global view** (``algo.global_view``, off by default): a map of every waypoint of the
  graph, what it sees of the users by attention on distance, with the fraction of users and
  of priority users within 0.1, 0.2 and 0.3 of the area's side (attention pools a mean and
  cannot count). Each UAV attends over the map twice, the second time also reading how much
  the other UAVs attend to each waypoint; the embedding of what it attends to joins the UAV's,
  and every move also gets its progress towards those waypoints. Without it a UAV sees only
  the waypoints it is at or can reach in one slot, so it cannot tell where on an unseen layout
  it should head (the generalist: README).
* **Map layers** (``algo.map_layers``, 0 by default, needs the global view): self-attention
  layers (a pre-norm transformer encoder) over the waypoints of each layout's map, so a
  waypoint's embedding can compare it with the rest of the map (the densest spot, the best
  one left beside another) before the UAVs attend over it. Without them each waypoint sees
  the users alone, and only the UAVs' softmax over the map compares waypoints.
* **Targets** (``algo.action=target``, off by default, needs the global view): the actor
  picks a waypoint of the map for each UAV to head for, scored by a pointer network's
  additive attention, and the move is the first hop of a fewest-hop path there
  (``FlyTowards``): PPO learns where to be, not how to fly there.
* **Deployment** (``algo.action=deployment``, off by default): the actor picks the fleet's
  deployment from the users alone, one waypoint after another, each pick seeing those before
  it (``rl_uav.learners.deployment``); the picks are assigned to the UAVs by fewest hops and
  flown as targets. PPO's ratio is taken per pick; the GNN is then the critic's only.
* **UAVs**: an embedding of the position and the slot (and, with ``algo.agent_id``, a
  one-hot of the UAV's index: the actor's only input that is not equivariant in the UAVs)
  plus the view from the waypoint the UAV is at, then a mean over the other UAVs of a
  message on the relative position.
* **Actor** (shared, decentralised): every legal next waypoint of a UAV is scored
  from [the UAV, the waypoint's view, that view minus the view from where the UAV is
  (the relative gain of the move), the other UAVs' mean, the move vector scaled so the
  UAV's longest move has length 1]. An action index means nothing to it, so the same
  network runs on any graph; the scores are the logits of a ``MaskedCategorical``.
* **Critic** (centralised): a permutation-invariant readout of the UAV embeddings
  gives the team's value.

Trained with TorchRL's ``ClipPPOLoss`` and ``GAE`` on whole episodes of B
environments, with the conventions of TorchRL's multi-agent PPO (and of MAPPO): tanh
layers with orthogonal init, a policy output of gain 0.01 (near-uniform start, but a
live gradient), a layer-normalised score head, Adam with eps 1e-5 and a linearly
annealed learning rate, an L2 value loss on a value output whose bias starts at the
first batch's mean return, and actor and critic gradients clipped separately. The
learner observes the slot, so the horizon is terminal for it: V(slot = T) is zero,
not bootstrapped.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.learners.base import EnvInfo, ModuleLearner, on_device
from rl_uav.learners.deployment import AssignPicks, DeploymentHead, SampleDeployment, teacher_cross_entropy, teacher_forced
from rl_uav.learners.features import agent_ids, distinct_rows

TEACHERS = ("none", "static_best")  # rl_uav.planners.teacher: the environment computes the labels

AGENT_IN = [
    ("agents", k)
    for k in ("position", "slot", "waypoint", "user_gain_db", "neighbours", "neighbour_position", "neighbour_gain_db")
]


@dataclass
class GNNACConfig:
    name: str = "gnn_ac"
    hidden: int = 64
    lr: float = 1e-3
    lr_end: float = 0.1  # the learning rate falls linearly to lr x lr_end at anneal_episodes
    anneal_episodes: int = 5000  # the default budget (train.episodes); a fixed number, so an extended run keeps its schedule
    adam_eps: float = 1e-5
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    critic_coef: float = 0.5
    epochs: int = 2  # PPO passes over each batch of episodes
    minibatch_size: int = 500  # transitions (environment x slot) per gradient step
    reward_scale: float = 0.01
    grad_clip: float = 1.0  # the actor's gradient norm
    critic_grad_clip: float = 10.0  # the critic's, clipped on its own
    # the actor also reads a one-hot of each UAV's index (MAPPO's agent id). The actor is
    # shared, so without it two UAVs on one waypoint see the same inputs, take the same
    # greedy move and never part again; with it the network is no longer equivariant in the UAVs
    agent_id: bool = False
    # every link to a user also carries how far the waypoint's gain to that user is above the
    # best gain any other UAV has to it now (the users a UAV would take over by flying there),
    # read from the other UAVs' observed gains. Without it a waypoint's view of the users is the
    # same whoever looks and wherever the others are, so UAVs cannot tell covered users from
    # uncovered ones. Costs B x N x (1 + D) x K links per pass: views are no longer shared
    coverage: bool = False
    # a global view of the layout: a map of every waypoint of the graph (how many users, and priority
    # users, lie within 0.1, 0.2 and 0.3 of the area's side of it, and what it sees of them by attention on distance).
    # Every UAV attends over the map, twice (the second time also reading where the others attend),
    # to pick where to head; the embedding of what it picked joins the UAV's, and every move is also
    # scored by how much closer it brings the UAV to the waypoints it attends to. Without it a UAV
    # sees only the waypoints it is at or can reach in one slot
    global_view: bool = False
    # kickstarting from a planner (training only): the environment labels every state of the
    # learner's own episodes with the teacher's move (DAgger's labels), and the loss adds the
    # cross-entropy of the policy to it, weighted teacher_coef at first and falling linearly to 0
    # at teacher_episodes, after which PPO alone trains. static_best: the flight to the best static
    # deployment of the episode's users (rl_uav.planners.teacher), which knows the channel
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
    # slot: the teacher re-assigns UAVs to its targets every slot (static_best's flight); episode:
    # once, from the episode's start, so each UAV's label leads to a target of its own all episode
    teacher_assignment: str = "slot"
    # with the global view: the loss also adds the cross-entropy of each UAV's attention over the
    # map to the waypoint the teacher flies it to, times this (and the teacher's falling weight):
    # it teaches where to head directly, the moves follow by their progress towards it
    teacher_goal_coef: float = 0.0
    # move: the actor picks each UAV's next waypoint among its legal moves; target: it picks any
    # waypoint of the map to head for (needs the map: algo.global_view=true), and the move is the
    # first hop of a fewest-hop path there (FlyTowards). PPO then learns where to be, not how to fly,
    # and a teacher's label is its target. deployment: the actor picks the fleet's deployment, N
    # waypoints one after another, each pick seeing the ones before (rl_uav.learners.deployment), from
    # the users alone; the picks are assigned to the UAVs by fewest hops and flown as targets. A
    # teacher's label is then its deployment, as a set
    action: str = "move"
    # with algo.action=deployment: the transformer layers over the waypoints of the deployment's encoder
    deployment_layers: int = 3
    # with algo.action=deployment: every waypoint also reads, for each pick, the shares of users and of
    # priority users within each radius that are nearer to it than to every pick so far (what it would
    # add to them: the marginal gain a greedy planner weighs), not only the picks' embeddings and distance
    deployment_marginal: bool = False
    # with the global view: this many self-attention layers (a transformer encoder, 4 heads) over the
    # map's waypoints of each layout, so a waypoint's embedding can compare it with the others (the
    # densest spot, the best one left given another). Without them each waypoint sees the users alone
    map_layers: int = 0
    device: str = "cpu"

    def validate(self, prefix: str = "algo") -> GNNACConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.hidden", self.hidden, 1, 4096)
        check_range(f"{prefix}.lr", self.lr, 0, 1, lo_open=True)
        check_range(f"{prefix}.lr_end", self.lr_end, 0, 1)
        check_range(f"{prefix}.anneal_episodes", self.anneal_episodes, 1, 10**9)
        check_range(f"{prefix}.adam_eps", self.adam_eps, 0, 1, lo_open=True)
        check_range(f"{prefix}.gamma", self.gamma, 0, 1)
        check_range(f"{prefix}.gae_lambda", self.gae_lambda, 0, 1)
        check_range(f"{prefix}.clip_epsilon", self.clip_epsilon, 0, 1, lo_open=True)
        check_range(f"{prefix}.entropy_coef", self.entropy_coef, 0, 10)
        check_range(f"{prefix}.critic_coef", self.critic_coef, 0, 100)
        check_range(f"{prefix}.epochs", self.epochs, 1, 1000)
        check_range(f"{prefix}.minibatch_size", self.minibatch_size, 1, 10**7)
        check_range(f"{prefix}.reward_scale", self.reward_scale, 0, None, lo_open=True)
        check_range(f"{prefix}.grad_clip", self.grad_clip, 0, None, lo_open=True)
        check_range(f"{prefix}.critic_grad_clip", self.critic_grad_clip, 0, None, lo_open=True)
        check_choice(f"{prefix}.teacher", self.teacher, list(TEACHERS))
        check_range(f"{prefix}.teacher_coef", self.teacher_coef, 0, 100)
        check_range(f"{prefix}.teacher_episodes", self.teacher_episodes, 1, 10**9)
        check_range(f"{prefix}.teacher_epochs", self.teacher_epochs, 0, 1000)
        check_range(f"{prefix}.teacher_replay", self.teacher_replay, 0, 10**7)
        check_range(f"{prefix}.teacher_replay_batch", self.teacher_replay_batch, 1, 10**6)
        if self.teacher_replay > 0 and (self.action != "deployment" or self.teacher == "none" or self.teacher_epochs == 0):
            raise ConfigError(f"{prefix}.teacher_replay", "is above 0, which replays labelled layouts in the teacher-forced passes: it needs algo.action=deployment, "
                              "a teacher (algo.teacher) and algo.teacher_epochs above 0")
        check_choice(f"{prefix}.teacher_assignment", self.teacher_assignment, ["slot", "episode"])
        check_range(f"{prefix}.teacher_goal_coef", self.teacher_goal_coef, 0, 100)
        if self.teacher_goal_coef > 0 and (self.teacher == "none" or not self.global_view):
            raise ConfigError(f"{prefix}.teacher_goal_coef", "is above 0, which needs a teacher (algo.teacher) and the map (algo.global_view=true)")
        check_choice(f"{prefix}.action", self.action, ["move", "target", "deployment"])
        if self.action == "target" and not self.global_view:
            raise ConfigError(f"{prefix}.action", "is target, which picks a waypoint of the map: it needs algo.global_view=true")
        if self.action in ("target", "deployment") and self.teacher_goal_coef > 0:
            raise ConfigError(f"{prefix}.teacher_goal_coef", f"is above 0, but with algo.action={self.action} the teacher's target is the action's label already: use 0")
        check_range(f"{prefix}.map_layers", self.map_layers, 0, 16)
        check_range(f"{prefix}.deployment_layers", self.deployment_layers, 1, 16)
        if self.deployment_marginal and self.action != "deployment":
            raise ConfigError(f"{prefix}.deployment_marginal", f"is true, which conditions the deployment's picks: it needs algo.action=deployment, got {self.action}")
        if self.action == "deployment" and self.map_layers > 0:
            raise ConfigError(f"{prefix}.map_layers", "is above 0, but with algo.action=deployment the actor reads no map of the GNN (its own encoder has algo.deployment_layers): use 0")
        if self.map_layers > 0 and not self.global_view:
            raise ConfigError(f"{prefix}.map_layers", "is above 0, which adds layers to the map: it needs algo.global_view=true")
        check_choice(f"{prefix}.device", self.device, ["cpu", "cuda"])
        if self.device == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"{prefix}.device", "is cuda, but torch sees no CUDA device here: use algo.device=cpu")
        return self


def mlp(*sizes: int, out_gain: float = 1.0) -> nn.Sequential:
    """Tanh layers, orthogonal init (gain 5/3 for tanh, ``out_gain`` on the last), zero biases."""
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        last = i == len(sizes) - 2
        layer = nn.Linear(a, b)
        nn.init.orthogonal_(layer.weight, out_gain if last else nn.init.calculate_gain("tanh"))
        nn.init.zeros_(layer.bias)
        layers += [layer] if last else [layer, nn.Tanh()]
    return nn.Sequential(*layers)


def gain_feature(gain_db: torch.Tensor) -> torch.Tensor:
    return (gain_db + 100.0) / 10.0  # ~[-1, 2] for -110..-80 dB


MAP_RADII = (0.1, 0.2, 0.3)  # algo.global_view: the map counts the users within each of these (x the area's side) of a waypoint
COVERAGE_CAP_DB = 30.0  # an excess gain above this counts the same: the user is taken over either way


def others_best_gain_db(gain_db: torch.Tensor) -> torch.Tensor:
    """For each UAV and user, the best gain [dB] any *other* UAV has to that user: ``[B, N, K]``.

    Two largest per user, so O(N K): the best UAV's "others" is the runner-up. With one
    UAV there are no others: -inf (every user is its to take)."""
    n = gain_db.shape[-2]
    if n == 1:
        return torch.full_like(gain_db, float("-inf"))
    top = gain_db.topk(2, dim=-2)  # [B, 2, K]
    is_best = torch.arange(n, device=gain_db.device).view(n, 1) == top.indices[..., :1, :]
    return torch.where(is_best, top.values[..., 1:2, :], top.values[..., :1, :])


def coverage_feature(gain_db: torch.Tensor, others_db: torch.Tensor) -> torch.Tensor:
    """How far a link's gain is above the best other UAV's to the same user, in 10 dB, in [0, 3]."""
    return ((gain_db - others_db) / 10.0).clamp(0.0, COVERAGE_CAP_DB / 10.0)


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


def first_of_each(inverse: torch.Tensor, count: int) -> torch.Tensor:
    """For each of ``count`` groups, the first position in ``inverse`` that belongs to it."""
    where = torch.arange(inverse.numel(), device=inverse.device)
    return torch.full((count,), inverse.numel(), device=inverse.device).scatter_reduce(0, inverse, where, "amin")


class UAVUserGNN(nn.Module):
    """Embeddings of the UAVs ``[B, N, H]`` and of each UAV's candidate moves ``[B, N, D, H]``.

    Attention over users: score = <query, key_k> / sqrt(H) + f(edge_k), edge_k = (gain
    feature, distance) of that link, f linear; the message is the weighted values plus a
    projection of the weighted edge features. Equivariant in the UAVs (shared weights,
    symmetric means) unless ``agent_ids`` is set, invariant to the order of the users.
    """

    def __init__(self, hidden: int, horizon: int, num_waypoints: int, agent_ids: int = 0, coverage: bool = False,
                 map_position: torch.Tensor | None = None, map_layers: int = 0):
        super().__init__()
        h = hidden
        self.hidden, self.horizon, self.num_waypoints, self.scale = h, horizon, num_waypoints, h**-0.5
        self.agent_ids = agent_ids  # N: a one-hot of the UAV's index joins its input (0: none, equivariant)
        self.uav_in = mlp(3 + agent_ids, h, h)  # position, slot[, agent id]
        self.user_in = mlp(3, h, h)  # position, tier
        self.waypoint_in = mlp(2, h, h)  # position
        self.key, self.value, self.query_w = nn.Linear(h, h), nn.Linear(h, h), nn.Linear(h, h)
        self.coverage = coverage  # a third link feature: the gain above the best other UAV's (per UAV, so no shared views)
        edges = 3 if coverage else 2  # (gain, distance[, coverage])
        self.edge_score, self.edge_value = nn.Linear(edges, 1), nn.Linear(edges, h)
        self.uav_uav = mlp(2 * h + 2, h, h)  # [self, other, relative position]
        self.cand_out = nn.Linear(4 * h + 2, h)  # [uav, the waypoint's view, view minus the view from here, team, move]
        nn.init.orthogonal_(self.cand_out.weight, nn.init.calculate_gain("tanh"))
        nn.init.zeros_(self.cand_out.bias)
        self.norm = nn.LayerNorm(h)
        self.global_view = map_position is not None  # [M, 2]: every waypoint of the graph (algo.global_view)
        self.keep_attention, self.last_attention = False, None
        if self.global_view:
            self.register_buffer("map_position", map_position.clone().float())
            self.map_in = mlp(2 + 2 * len(MAP_RADII), h, h)  # position, the fraction of users (and priority users) near it
            self.map_score, self.map_value = nn.Linear(1, 1), nn.Linear(1, h)  # the distance as link feature
            self.map_norm = nn.LayerNorm(h)
            self.goal_q, self.goal_k, self.goal_v = nn.Linear(h, h), nn.Linear(h, h), nn.Linear(h, h)
            self.goal_edge = nn.Linear(3, 1)  # [distance from me, from the nearest other UAV, the others' attention]
            self.goal_out = nn.Linear(h, h)
            self.goal_move = nn.Linear(1, h, bias=False)  # a move's progress towards where the UAV attends
        self.map_encoder = None
        if map_layers and self.global_view:  # waypoint <-> waypoint, per layout (dropout 0: seeded runs repeat)
            layer = nn.TransformerEncoderLayer(h, nhead=4 if h % 4 == 0 else 1, dim_feedforward=2 * h, dropout=0.0, batch_first=True, norm_first=True)
            self.map_encoder = nn.TransformerEncoder(layer, map_layers, enable_nested_tensor=False)

    def attend(self, query, keys, values, edges):
        """query [R, Q, H], keys/values [R, K, H], link features ``edges`` (each [R, Q, K]) -> [R, Q, H]."""
        w_s = self.edge_score.weight[0]
        score = torch.bmm(query, keys.transpose(1, 2)) * self.scale
        for i, e in enumerate(edges):
            score = score + e * w_s[i]
        w = torch.softmax(score + self.edge_score.bias[0], -1)
        edge_mean = torch.stack([(w * e).sum(-1) for e in edges], -1)  # the weighted link features
        return torch.bmm(w, values) + self.edge_value(edge_mean)

    def users_tower(self, users):
        """Keys and values of each distinct snapshot of users ``[U, K, H]`` and the snapshot of every row ``[B]``."""
        distinct, snap = distinct_rows(users)
        usr = self.user_in(distinct)
        return self.key(usr), self.value(usr), distinct, snap

    def waypoint_views(self, keys, values, users, snap, waypoint, position, gain_db, neighbours=None, nb_position=None, nb_gain_db=None):
        """What every waypoint in play sees of the users, once per distinct (snapshot, waypoint).

        The waypoints in play are where each UAV is (``waypoint`` [B, N], ``position``,
        ``gain_db`` [B, N, K]) and, if given, its candidate moves (``neighbours`` [B, N, D],
        ...). Returns the distinct views ``[P, H]`` and, for every UAV, the index of the view
        from where it is followed by those of its moves ``[B, N, 1 + D]``."""
        b, n, k = gain_db.shape
        ids = waypoint.unsqueeze(-1) if neighbours is None else torch.cat([waypoint.unsqueeze(-1), neighbours], -1)
        j = ids.shape[-1]
        key = (snap.view(b, 1, 1) * self.num_waypoints + ids).reshape(-1)
        distinct, inverse = torch.unique(key, return_inverse=True)  # sorted: grouped by snapshot
        first = first_of_each(inverse, distinct.numel())
        # each distinct view's position and gains, read from its first occurrence (here, or a move)
        uav_row, col = first // j, first % j
        pos, gain = position.reshape(-1, 2)[uav_row], gain_db.reshape(-1, k)[uav_row]
        if neighbours is not None:
            move_row = uav_row * (j - 1) + (col - 1).clamp_min(0)
            is_move = (col > 0).unsqueeze(-1)
            pos = torch.where(is_move, nb_position.reshape(-1, 2)[move_row], pos)
            gain = torch.where(is_move, nb_gain_db.reshape(-1, k)[move_row], gain)
        snap_p = distinct // self.num_waypoints
        # the P views, padded to [U, width] so each snapshot's waypoints attend in one batched product
        u = keys.shape[0]
        rank = torch.arange(snap_p.numel(), device=snap_p.device) - torch.searchsorted(snap_p, snap_p)
        width = int(rank.max()) + 1
        slot = snap_p * width + rank
        emb = self.waypoint_in(pos)  # [P, H]
        dist = (pos.unsqueeze(1) - users[snap_p, :, :2]).norm(dim=-1)  # [P, K]

        def padded(x):
            return x.new_zeros(u * width, x.shape[-1]).index_copy(0, slot, x).view(u, width, -1)

        seen = self.attend(padded(self.query_w(emb)), keys, values, [padded(gain_feature(gain)), padded(dist)])
        return self.norm(emb + seen.reshape(u * width, -1)[slot]), inverse.view(b, n, j)

    def coverage_views(self, keys, values, users, snap, waypoint, position, gain_db, neighbours=None, nb_position=None, nb_gain_db=None):
        """:meth:`waypoint_views` with the coverage feature: one view per UAV and waypoint in play.

        A view now depends on who looks (the others' best gains are the looker's others), so
        nothing is shared: the rows' queries attend to their snapshot's users in one batched
        product. Returns the views ``[B N (1 + D), H]`` and their index ``[B, N, 1 + D]``."""
        b, n, k = gain_db.shape
        others = others_best_gain_db(gain_db).unsqueeze(2)  # [B, N, 1, K]
        pos, gain = position.unsqueeze(2), gain_db.unsqueeze(2)  # [B, N, 1, 2], [B, N, 1, K]
        if neighbours is not None:
            pos, gain = torch.cat([pos, nb_position], 2), torch.cat([gain, nb_gain_db], 2)
        j = pos.shape[2]
        emb = self.waypoint_in(pos)  # [B, N, J, H]
        row_users = users[snap, :, :2]  # [B, K, 2]
        dist = (pos.unsqueeze(-2) - row_users[:, None, None]).norm(dim=-1)  # [B, N, J, K]
        # one snapshot (static users): every row's queries against the same keys, one product
        r, keys, values = (1, keys, values) if keys.shape[0] == 1 else (b, keys[snap], values[snap])
        edges = [x.reshape(r, -1, k) for x in (gain_feature(gain), dist, coverage_feature(gain, others))]
        seen = self.attend(self.query_w(emb).reshape(r, -1, self.hidden), keys, values, edges)
        views = self.norm(emb + seen.view(b, n, j, -1)).reshape(b * n * j, -1)
        return views, torch.arange(b * n * j, device=views.device).view(b, n, j)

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
        world = self.map_norm(emb + seen)
        return world if self.map_encoder is None else self.map_encoder(world)

    def goal(self, uav, position, snap, views, nb_position=None):
        """Where each UAV heads: (the embedding of the map it attends to ``[B, N, H]``, each move's
        progress towards it ``[B, N, D]`` or None). Two rounds: the second also reads how much the
        other UAVs attend to each waypoint, so the UAVs can share the map out between them."""
        attention = self.goal_attention(uav, self.map_distances(position), snap, views)
        self.last_attention = attention if self.keep_attention else None  # for the teacher's goal term
        goal = self.goal_out(torch.bmm(attention, self.goal_v(views)[snap]))
        if nb_position is None:
            return goal, None
        return goal, progress_towards(attention, position, nb_position, self.map_position)

    def goal_attention(self, uav, distances, snap, views):
        """Each UAV's attention over the map ``[B, N, M]`` (:meth:`goal`'s two rounds), from its
        :meth:`map_distances`."""
        from_me, from_others = distances
        k = self.goal_k(views)[snap]  # [B, M, H]
        score = torch.bmm(self.goal_q(uav), k.transpose(1, 2)) * self.scale  # [B, N, M]
        w_e = self.goal_edge.weight[0]
        score = score + from_me * w_e[0] + from_others * w_e[1] + self.goal_edge.bias[0]
        attention = torch.softmax(score, -1)
        others_attention = attention.sum(1, keepdim=True) - attention  # on each waypoint, by the other UAVs
        return torch.softmax(score + others_attention * w_e[2], -1)

    def embed_uavs(self, position, slot, here):
        """Each UAV's embedding ``[B, N, H]``: its position, slot (and id) plus ``here``, the view from
        where it is, then a mean over the other UAVs of a message on the relative position."""
        n, h = position.shape[-2], self.hidden
        own = [position, slot.float() / self.horizon]
        if self.agent_ids:
            own.append(agent_ids(position, self.agent_ids))
        uav = self.uav_in(torch.cat(own, -1)) + here
        # UAV -> UAV: mean over the others of a message on [self, other, relative position]; the
        # message's first layer is split, so its self and other parts run once per UAV
        first, rest = self.uav_uav[0], self.uav_uav[1:]
        w = first.weight
        rel = position.unsqueeze(1) - position.unsqueeze(2)  # [B, N, N, 2]
        pre = (nn.functional.linear(uav, w[:, :h], first.bias).unsqueeze(2) + nn.functional.linear(uav, w[:, h:2 * h]).unsqueeze(1)
               + nn.functional.linear(rel, w[:, 2 * h:]))
        others = ~torch.eye(n, dtype=torch.bool, device=uav.device)
        return uav + (rest(pre) * others.view(1, n, n, 1)).sum(2) / max(n - 1, 1)

    def map_distances(self, position):
        """(each UAV's distance to every waypoint of the map, the nearest other UAV's) ``[B, N, M]`` each."""
        b, n, _ = position.shape
        from_me = (position.unsqueeze(2) - self.map_position).norm(dim=-1)  # [B, N, M]
        if n == 1:  # no others: every waypoint is farther from them than the unit square's diagonal
            return from_me, torch.full_like(from_me, 2.0)
        others = ~torch.eye(n, dtype=torch.bool, device=position.device)
        pair = from_me.unsqueeze(1).expand(b, n, n, -1)  # [B, i, j, M]: UAV j's distance
        return from_me, pair.masked_fill(~others.view(1, n, n, 1), float("inf")).amin(2)

    def target_inputs(self, position, slot, waypoint, gain_db, users):
        """What the target actor (``algo.action=target``) scores the map from: (the UAVs with what
        they attend to on the map ``[B, N, H]``, the map of each snapshot ``[U, M, H]``, each row's
        snapshot ``[B]``, their attention over it ``[B, N, M]``, their :meth:`map_distances`). No
        candidate moves: the flight to a target is FlyTowards' path."""
        keys, values, distinct, snap = self.users_tower(users)
        views_of = self.coverage_views if self.coverage else self.waypoint_views
        views, which = views_of(keys, values, distinct, snap, waypoint, position, gain_db)
        uav = self.embed_uavs(position, slot, views[which[..., 0]])
        world = self.map_views(keys, values, distinct)
        distances = self.map_distances(position)
        attention = self.goal_attention(uav, distances, snap, world)
        goal = self.goal_out(torch.bmm(attention, self.goal_v(world)[snap]))
        return uav + goal, world, snap, attention, distances

    def forward(self, position, slot, waypoint, gain_db, neighbours, nb_position, nb_gain_db, users, candidates: bool = True):
        """``candidates=False`` skips the candidate moves (the critic needs the UAVs only): ``(uav, None)``."""
        b, n, _ = position.shape
        h = self.hidden
        keys, values, distinct, snap = self.users_tower(users)
        moves = (neighbours, nb_position, nb_gain_db) if candidates else ()
        views_of = self.coverage_views if self.coverage else self.waypoint_views
        views, which = views_of(keys, values, distinct, snap, waypoint, position, gain_db, *moves)
        here = views[which[..., 0]]  # [B, N, H]: what each UAV sees from where it is
        uav = self.embed_uavs(position, slot, here)
        progress = None
        if self.global_view:
            goal, progress = self.goal(uav, position, snap, self.map_views(keys, values, distinct), nb_position if candidates else None)
            uav = uav + goal
        if not candidates:
            return uav, None
        team = (uav.sum(1, keepdim=True) - uav) / max(n - 1, 1)
        move = nb_position - position.unsqueeze(2)  # [B, N, D, 2]
        move = move / move.norm(dim=-1, keepdim=True).amax(-2, keepdim=True).clamp_min(1e-6)
        # cand_out's first layer on [uav, cand, cand - here, team, move], written so that the
        # per-UAV part runs once per UAV and the waypoint part once per distinct view
        first = self.cand_out
        w = first.weight
        w_uav, w_cand, w_rel, w_team, w_move = w[:, :h], w[:, h:2 * h], w[:, 2 * h:3 * h], w[:, 3 * h:4 * h], w[:, 4 * h:]
        per_uav = nn.functional.linear(uav, w_uav) + nn.functional.linear(team, w_team, first.bias) - nn.functional.linear(here, w_rel)
        per_move = nn.functional.linear(views, w_cand + w_rel)[which[..., 1:]] + nn.functional.linear(move, w_move)
        if progress is not None:
            per_move = per_move + self.goal_move(progress.unsqueeze(-1))
        return uav, torch.tanh(per_uav.unsqueeze(2) + per_move)


def flat_inputs(*xs, tails=(2, 2, 1, 2, 2, 3, 3, 2)):
    """Any leading batch dims (envs, slots) folded into one: (lead shape, inputs). ``tails``: the
    trailing dims of each (position, slot, waypoint, gains, neighbours, nb position, nb gains, users)."""
    lead = xs[0].shape[:-2]
    return lead, [x.reshape(-1, *x.shape[x.dim() - t:]) for x, t in zip(xs, tails)]


class ActorHead(nn.Module):
    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn = gnn
        self.score = nn.Sequential(nn.LayerNorm(hidden), mlp(hidden, hidden, 1, out_gain=0.01))
        self.keep_logits = False  # keep the last output (with its graph) for a second loss on the same pass
        self.last_logits = None

    def forward(self, *inputs):
        lead, xs = flat_inputs(*inputs)
        _, cand = self.gnn(*xs)
        logits = self.score(cand).squeeze(-1)  # [B, N, D]
        logits = logits.view(*lead, *logits.shape[1:])
        if self.keep_logits:
            self.last_logits = logits
        return logits


class TargetActorHead(nn.Module):
    """``algo.action=target``: each UAV's logits over every waypoint of the map ``[B, N, M]``, the
    waypoint to head for (the move is then the first hop of a fewest-hop path to it,
    :class:`FlyTowards`). A pointer network's additive attention (Vinyals et al. 2015):
    v . tanh(W_u uav + W_m waypoint + W_e edges), the edges being the waypoint's distance from the
    UAV, from the nearest other UAV, its hops from the UAV, and how much the other UAVs attend to it
    on the map (:meth:`UAVUserGNN.goal_attention`), so the UAVs can share the map out. One tanh over
    [B, N, M, H] and no layer on it: that tensor is what the head costs."""

    EDGES = 4

    def __init__(self, gnn: UAVUserGNN, hidden: int, hops: torch.Tensor):
        super().__init__()
        self.gnn = gnn
        self.register_buffer("hops", hops.float() / hops.max().clamp_min(1))  # [M, M], in the graph's diameters
        self.uav_w, self.map_w = nn.Linear(hidden, hidden), nn.Linear(hidden, hidden, bias=False)
        for layer in (self.uav_w, self.map_w):
            nn.init.orthogonal_(layer.weight, nn.init.calculate_gain("tanh"))
        nn.init.zeros_(self.uav_w.bias)
        self.edge_w = nn.Linear(self.EDGES, hidden, bias=False)
        self.score = nn.Linear(hidden, 1)
        nn.init.orthogonal_(self.score.weight, 0.01)  # a near-uniform start over the map, with a live gradient
        nn.init.zeros_(self.score.bias)
        self.keep_logits, self.last_logits = False, None

    def forward(self, *inputs):
        lead, (position, slot, waypoint, gain_db, _, _, _, users) = flat_inputs(*inputs)
        uav, world, snap, attention, (from_me, from_others) = self.gnn.target_inputs(position, slot, waypoint, gain_db, users)
        others = attention.sum(1, keepdim=True) - attention  # [B, N, M]
        edges = torch.stack([from_me, from_others, self.hops[waypoint], others], -1)
        base = self.uav_w(uav).unsqueeze(2) + self.map_w(world)[snap].unsqueeze(1)  # [B, N, M, H]
        logits = self.score(torch.tanh(base + self.edge_w(edges))).squeeze(-1)
        logits = logits.view(*lead, *logits.shape[1:])
        if self.keep_logits:
            self.last_logits = logits
        return logits


class FlyTowards(TensorDictModuleBase):
    """The move ``("agents", "action")`` towards each UAV's ``("agents", "target")``: the legal move
    that leaves the fewest hops to it, then the nearest to it in the plane, then the first listed.
    At the target that is hovering."""

    in_keys = [("agents", "target"), ("agents", "neighbours"), ("agents", "action_mask")]
    out_keys = [("agents", "action")]

    def __init__(self, hops: torch.Tensor, waypoint_position: torch.Tensor):
        super().__init__()
        self.register_buffer("hops", hops.clone())
        self.register_buffer("xy", waypoint_position.clone().float())

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        target = td.get(("agents", "target")).unsqueeze(-1)  # [..., N, 1]
        nb = td.get(("agents", "neighbours"))  # [..., N, D]
        left = self.hops[nb, target].float()
        # a tie-break below one hop: positions are in the area's side, so a distance is under 1.5
        left = left + (self.xy[nb] - self.xy[target]).norm(dim=-1) / 3.0
        td.set(("agents", "action"), left.masked_fill(~td.get(("agents", "action_mask")), float("inf")).argmin(-1))
        return td


class GreedyTarget(TensorDictModuleBase):
    in_keys = [("agents", "target_logits")]
    out_keys = [("agents", "target")]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td.set(("agents", "target"), td.get(("agents", "target_logits")).argmax(-1))
        return td


class CriticHead(nn.Module):
    """Centralised value of the team, the same for every agent ``[B, N, 1]``."""

    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn, self.value = gnn, mlp(2 * hidden, hidden, 1)
        self.register_buffer("bias_set", torch.tensor(False))  # the output bias starts at the first batch's mean return

    def forward(self, position, slot, waypoint, gain_db, users):
        lead, (position, slot, waypoint, gain_db, users) = flat_inputs(position, slot, waypoint, gain_db, users, tails=(2, 2, 1, 2, 2))
        uav, _ = self.gnn(position, slot, waypoint, gain_db, None, None, None, users, candidates=False)
        pooled = torch.cat([uav.mean(-2), uav.amax(-2)], -1)
        value = self.value(pooled).unsqueeze(-2).expand(*uav.shape[:-1], 1)
        return value.reshape(*lead, *value.shape[1:])


class GreedyFromLogits(TensorDictModuleBase):
    in_keys = [("agents", "logits"), ("agents", "action_mask")]
    out_keys = [("agents", "action")]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        logits = td.get(("agents", "logits")).masked_fill(~td.get(("agents", "action_mask")), float("-inf"))
        td.set(("agents", "action"), logits.argmax(-1))
        return td


def mean_return(reward: torch.Tensor, gamma: float) -> float:
    """Mean discounted return-to-go of whole episodes ``reward`` [B, T, ...] (T = the horizon)."""
    t = reward.shape[1]
    discount = gamma ** torch.arange(t, dtype=reward.dtype)
    # G_t = sum_{s >= t} gamma^(s - t) r_s, every t at once: a triangular matrix product
    tri = torch.triu(discount.view(1, t) / discount.view(t, 1))
    return float(torch.einsum("ts,bs...->bt...", tri, reward).mean())


class GNNAC(ModuleLearner):
    config_class = GNNACConfig

    def __init__(self, cfg: GNNACConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        from tensordict.nn import TensorDictSequential
        from torchrl.modules import MaskedCategorical, ProbabilisticActor
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        torch.manual_seed(seed)  # network initialisation
        self.device = torch.device(cfg.device)
        in_keys = [*AGENT_IN, "users"]
        h, m = cfg.hidden, info.num_waypoints
        # separate GNNs for actor and critic (no shared gradients between the two losses)
        ids = info.num_agents if cfg.agent_id else 0  # the actor only: the critic's team value stays invariant
        if cfg.global_view and info.waypoint_position is None:
            raise ConfigError("algo.global_view", "is true, but this environment gives no waypoint positions for the map")
        map_position = info.waypoint_position if cfg.global_view else None
        self.targeting, self.deploying = cfg.action == "target", cfg.action == "deployment"
        if (self.targeting or self.deploying) and info.neighbours is None:
            raise ConfigError("algo.action", f"is {cfg.action}, but this environment gives no neighbour table to find paths on")
        if self.deploying and info.waypoint_position is None:
            raise ConfigError("algo.action", "is deployment, but this environment gives no waypoint positions to pick from")
        # the actor's output: logits over each UAV's moves, over the map's waypoints for each UAV, or
        # over the map for each pick of the fleet's deployment (algo.action)
        self.logits_key, self.action_key = {"move": (("agents", "logits"), ("agents", "action")), "target": (("agents", "target_logits"), ("agents", "target")),
                                            "deployment": (("agents", "pick_logits"), ("agents", "pick"))}[cfg.action]
        if self.deploying:  # the users alone decide the deployment: no GNN in the actor
            head = DeploymentHead(info.waypoint_position, h, cfg.deployment_layers, cfg.deployment_marginal)
            in_keys = ["users", ("agents", "pick")]  # PPO's pass scores the stored picks, each given those before it
        else:
            gnn = UAVUserGNN(h, info.horizon, m, ids, cfg.coverage, map_position, cfg.map_layers)
            head = TargetActorHead(gnn, h, info.hops) if self.targeting else ActorHead(gnn, h)
        self.actor_net = TensorDictModule(head, in_keys=in_keys, out_keys=[self.logits_key])
        # the critic reads no candidate moves, whose gains [B, T, N, D, K] are most of an observation
        critic_keys = [("agents", k) for k in ("position", "slot", "waypoint", "user_gain_db")] + ["users"]
        self.critic = TensorDictModule(CriticHead(UAVUserGNN(h, info.horizon, m, coverage=cfg.coverage, map_position=map_position), h),
                                       in_keys=critic_keys, out_keys=[("agents", "state_value")])
        if self.deploying:  # collection samples the picks in sequence, which ProbabilisticActor cannot
            self.actor = ProbabilisticActor(
                self.actor_net, in_keys={"logits": self.logits_key}, out_keys=[self.action_key], distribution_class=torch.distributions.Categorical,
                return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
            )
            fly = TensorDictSequential(AssignPicks(info.hops), FlyTowards(info.hops, info.waypoint_position))
            self.explore_policy = TensorDictSequential(SampleDeployment(head, info.num_agents, greedy=False), fly)
            self.greedy = TensorDictSequential(SampleDeployment(head, info.num_agents, greedy=True), fly)
        elif self.targeting:  # every waypoint of the map is a legal target; the flight there is FlyTowards'
            self.actor = ProbabilisticActor(
                self.actor_net, in_keys={"logits": self.logits_key}, out_keys=[self.action_key], distribution_class=torch.distributions.Categorical,
                return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
            )
            fly = FlyTowards(info.hops, info.waypoint_position)
            self.explore_policy = TensorDictSequential(self.actor, fly)
            self.greedy = TensorDictSequential(self.actor_net, GreedyTarget(), fly)
        else:
            self.actor = ProbabilisticActor(
                self.actor_net, in_keys={"logits": self.logits_key, "mask": ("agents", "action_mask")}, out_keys=[self.action_key],
                distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
            )
            self.explore_policy = self.actor
            self.greedy = TensorDictSequential(self.actor_net, GreedyFromLogits())
        self.explore_policy.to(self.device), self.greedy.to(self.device), self.critic.to(self.device)
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coef,
                                critic_coeff=cfg.critic_coef, loss_critic_type="l2", normalize_advantage=True,
                                normalize_advantage_exclude_dims=(-2,))
        self.loss.set_keys(action=self.action_key, sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
                           reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"))
        # deactivate_vmap: the network dedupes users and waypoints with torch.unique, which vmap cannot batch
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.critic, average_gae=False, deactivate_vmap=True)
        self.gae.set_keys(value=("agents", "state_value"), reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"),
                          advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.loss.set_keys(advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.optimiser = torch.optim.Adam(self.actor_params + self.critic_params, lr=cfg.lr, eps=cfg.adam_eps)
        self.lr = cfg.lr
        self.teacher_weight = cfg.teacher_coef if cfg.teacher != "none" else 0.0
        self.layouts = None  # algo.teacher_replay: the labelled layouts the teacher-forced passes draw from
        if cfg.teacher_replay > 0:
            from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
            from torchrl.data.replay_buffers import RandomSampler

            self.layouts = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.teacher_replay), sampler=RandomSampler(),
                                                  batch_size=cfg.teacher_replay_batch, generator=self.rng)

    def env_options(self) -> dict:
        teacher = None if self.cfg.teacher == "none" else {"name": self.cfg.teacher, "assignment": self.cfg.teacher_assignment}
        return {"user_features": True, "teacher": teacher}

    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return on_device(self.explore_policy if explore else self.greedy, self.device)

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        c = self.cfg
        frac = min(1.0, episodes_done / c.anneal_episodes)
        self.lr = c.lr * (1.0 - frac * (1.0 - c.lr_end))
        for group in self.optimiser.param_groups:
            group["lr"] = self.lr
        if c.teacher == "none":
            return {"lr": self.lr}
        self.teacher_weight = c.teacher_coef * max(0.0, 1.0 - episodes_done / c.teacher_episodes)
        return {"lr": self.lr, "teacher_weight": self.teacher_weight}

    def targets(self, batch: TensorDictBase) -> TensorDictBase:
        """GAE advantages and value targets of B whole episodes ``[B, T]``, in place.

        The horizon is terminal (``terminated`` = the episode's end): the learner sees
        the slot, so the state after the last slot has no future to bootstrap from."""
        c = self.cfg
        nxt = batch.get("next")
        n = self.info.num_agents
        nxt.set(("agents", "reward"), nxt.get(("agents", "reward")) * c.reward_scale)
        done = nxt.get("done")
        for key, value in (("done", done), ("terminated", nxt.get("terminated") | done)):
            nxt.set(("agents", key), value.unsqueeze(-2).expand(*value.shape[:-1], n, 1))
        critic = self.critic.module
        if not bool(critic.bias_set):  # the value output starts at the return scale, not at 0
            with torch.no_grad():
                critic.value[-1].bias.fill_(mean_return(nxt.get(("agents", "reward")).cpu(), c.gamma))
                critic.bias_set.fill_(True)
        # GAE on what the critic reads (it stacks s and s' of every key it is given)
        keys = [*self.critic.in_keys, ("agents", "reward"), ("agents", "done"), ("agents", "terminated")]
        critic_view = batch.select(*self.critic.in_keys, *(("next", *((k,) if isinstance(k, str) else k)) for k in keys))
        with torch.no_grad():
            self.gae(critic_view)
        for key in (("agents", "advantage"), ("agents", "value_target"), ("agents", "state_value")):
            batch.set(key, critic_view.get(key))
        return batch

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """PPO on B whole episodes ``[B, T]``."""
        c = self.cfg
        batch = self.targets(batch.to(self.device))
        imitate = self.teacher_weight > 0
        # the PPO loss keeps its distribution to itself: the actor keeps the logits of the loss's
        # own pass, so the teacher's term costs no second pass through the network
        goal = imitate and c.teacher_goal_coef > 0
        self.actor_net.module.keep_logits = imitate
        if goal:
            self.actor_net.module.gnn.keep_attention = True
        # what the loss reads, and nothing of "next" (the minibatches are gathers of these)
        label = ("agents", "teacher_target") if self.targeting or self.deploying else ("agents", "teacher_moves")
        flat = batch.select(*self.actor_net.in_keys, *self.critic.in_keys, ("agents", "action_mask"), self.action_key, ("agents", "action_log_prob"),
                            ("agents", "advantage"), ("agents", "value_target"), *([label] if imitate else []),
                            *([("agents", "teacher_target")] if goal else [])).reshape(-1)
        stats = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "entropy": 0.0, "grad_norm": 0.0, "critic_grad_norm": 0.0}
        if imitate:
            stats.update(loss_teacher=0.0, teacher_agreement=0.0)
        if goal:
            stats.update(loss_teacher_goal=0.0)
        steps = 0
        for _ in range(c.epochs):
            for mb in self.minibatches(flat):
                out = self.loss(mb)
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                if imitate:  # kickstarting: the cross-entropy to the teacher's moves in these states
                    cross_entropy, agreement = self.teacher_loss(mb, self.actor_net.module.last_logits)
                    loss = loss + self.teacher_weight * cross_entropy
                    stats["loss_teacher"] += float(cross_entropy.detach())
                    stats["teacher_agreement"] += agreement
                if goal:  # where to head: the map attention of the same pass, to the teacher's target
                    goal_ce = self.goal_loss(mb, self.actor_net.module.gnn.last_attention)
                    loss = loss + self.teacher_weight * c.teacher_goal_coef * goal_ce
                    stats["loss_teacher_goal"] += float(goal_ce.detach())
                self.optimiser.zero_grad()
                loss.backward()
                gn = torch.nn.utils.clip_grad_norm_(self.actor_params, c.grad_clip)
                cgn = torch.nn.utils.clip_grad_norm_(self.critic_params, c.critic_grad_clip)
                self.optimiser.step()
                for k in ("loss_objective", "loss_critic", "loss_entropy", "entropy"):
                    stats[k] += float(out[k].detach())
                stats["grad_norm"] += float(gn)
                stats["critic_grad_norm"] += float(cgn)
                steps += 1
        self.actor_net.module.keep_logits, self.actor_net.module.last_logits = False, None
        if goal:
            self.actor_net.module.gnn.keep_attention, self.actor_net.module.gnn.last_attention = False, None
        if imitate and self.layouts is not None:
            self.remember_layouts(flat)
        steps_per_pass = -(-flat.shape[0] // c.minibatch_size)
        for _ in range(c.teacher_epochs if imitate else 0):  # DAgger: the teacher's labels alone, more passes
            if self.layouts is not None:  # fresh layouts of all training so far, as many steps as a pass over the batch
                draws = (self.layouts.sample().to(self.device) for _ in range(steps_per_pass))
            else:
                draws = self.minibatches(flat)
            for mb in draws:
                if self.deploying:  # the teacher's own deployment as the picks made so far (teacher forcing)
                    mb.set(self.action_key, teacher_forced(mb.get(("agents", "teacher_target")), self.rng))
                cross_entropy, _ = self.teacher_loss(mb, self.actor_net(mb.select(*self.actor_net.in_keys))[self.logits_key])
                self.optimiser.zero_grad()
                (self.teacher_weight * cross_entropy).backward()
                torch.nn.utils.clip_grad_norm_(self.actor_params, c.grad_clip)
                self.optimiser.step()
        return {k: v / steps for k, v in stats.items()}

    def remember_layouts(self, flat: TensorDictBase) -> None:
        """Adds one row of each distinct layout of the batch's rows ``flat``, its users with the
        teacher's deployment, to the layouts the teacher-forced passes draw from (algo.teacher_replay)."""
        distinct, inverse = distinct_rows(flat.get("users"))
        first = first_of_each(inverse, distinct.shape[0])
        self.layouts.extend(flat[first].select("users", ("agents", "teacher_target")).cpu())

    def minibatches(self, flat: TensorDictBase):
        """One pass over ``flat`` in a fresh random order, ``algo.minibatch_size`` rows at a time."""
        order = torch.randperm(flat.shape[0], generator=self.rng)
        for start in range(0, flat.shape[0], self.cfg.minibatch_size):
            yield flat[order[start:start + self.cfg.minibatch_size]]

    def teacher_loss(self, mb: TensorDictBase, logits: torch.Tensor) -> tuple[torch.Tensor, float]:
        """(the policy's mean cross-entropy to the teacher, the fraction of UAVs whose greedy move is
        one of the teacher's) over a minibatch, from the policy's ``logits``. The teacher's label is a
        set of equally good moves (``("agents", "teacher_moves")``), so the loss is -log of the
        probability the policy gives the set. With ``algo.action=target`` the label is the waypoint the
        teacher flies each UAV to (``("agents", "teacher_target")``) and the logits are over the map; with
        ``algo.action=deployment`` the label is the teacher's deployment, as a set, and every pick's
        cross-entropy is to the teacher's waypoints not among the picks before it."""
        if self.deploying:
            return teacher_cross_entropy(logits, mb.get(self.action_key), mb.get(("agents", "teacher_target")))
        if self.targeting:
            target = mb.get(("agents", "teacher_target")).unsqueeze(-1)
            cross_entropy = -logits.log_softmax(-1).gather(-1, target).mean()
            return cross_entropy, float((logits.argmax(-1, keepdim=True) == target).float().mean())
        logits = logits.masked_fill(~mb.get(("agents", "action_mask")), float("-inf"))
        teacher = mb.get(("agents", "teacher_moves"))
        log_p = logits.log_softmax(-1)
        cross_entropy = -log_p.masked_fill(~teacher, float("-inf")).logsumexp(-1).mean()
        agreement = float(teacher.gather(-1, logits.argmax(-1, keepdim=True)).float().mean())
        return cross_entropy, agreement

    @staticmethod
    def goal_loss(mb: TensorDictBase, attention: torch.Tensor) -> torch.Tensor:
        """The mean cross-entropy of each UAV's attention over the map ``[R, N, M]`` to the waypoint
        the teacher flies it to (``("agents", "teacher_target")`` [R, N])."""
        target = mb.get(("agents", "teacher_target")).unsqueeze(-1)
        return -attention.gather(-1, target).clamp_min(1e-12).log().mean()

    def state_dict(self) -> dict:
        state = {**super().state_dict(), "loss": self.loss.state_dict(), "optimiser": self.optimiser.state_dict()}
        if self.layouts is not None:
            state["teacher_replay"] = self.layouts.state_dict()
        return state

    training_only_state = ("teacher_replay",)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.loss.load_state_dict(state["loss"])
        self.optimiser.load_state_dict(state["optimiser"])
        if self.layouts is not None and "teacher_replay" in state:  # (left out when the run is only scored again)
            self.layouts.load_state_dict(state["teacher_replay"])
            self.layouts.set_rng(self.rng)  # the buffer restores a generator of its own: draw from the learner's again


