"""GVis&Comm-style actor-critic: a graph neural network over UAV, waypoint and user nodes, PPO.

The per-layout baseline (iGCVis). The generalist, trained for any user layout (a map of the
whole graph, a teacher, the fleet's deployment as one action), extends it in
:mod:`rl_uav.learners.generalist`.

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
not bootstrapped. Every update returns PPO's diagnostics (approximate KL, clip fraction,
explained variance, entropy, gradient norms), which training logs to TensorBoard.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.learners.base import EnvInfo, ModuleLearner, on_device
from rl_uav.learners.features import agent_ids, distinct_rows, gain_feature

AGENT_IN = [
    ("agents", k)
    for k in ("position", "slot", "waypoint", "user_gain_db", "neighbours", "neighbour_position", "neighbour_gain_db")
]
CRITIC_IN = [("agents", k) for k in ("position", "slot", "waypoint", "user_gain_db")] + ["users"]

#: PPO's loss terms, summed in this order (then any term a loss adds: the teacher's)
PPO_TERMS = ("loss_objective", "loss_critic", "loss_entropy")
#: what ``update`` returns, averaged over its gradient steps (``train/<name>`` in TensorBoard)
PPO_DIAGNOSTICS = (*PPO_TERMS, "entropy", "kl_approx", "clip_fraction", "explained_variance", "grad_norm", "critic_grad_norm")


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
    epochs: int = 2  # PPO passes over each batch of episodes (tuned: 2 beat 4 on held-out scenarios)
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
    device: str = "cpu"
    #: fields added after checkpoints were written, each off by default: a checkpoint without one
    #: is of a run that had its default (``rl_uav.experiment.checkpoints``)
    added_fields: ClassVar[tuple[str, ...]] = ("agent_id", "coverage")
    #: options removed, with the value whose runs today's code reproduces
    removed_fields: ClassVar[dict[str, object]] = {}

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


def first_of_each(inverse: torch.Tensor, count: int) -> torch.Tensor:
    """For each of ``count`` groups, the first position in ``inverse`` that belongs to it."""
    where = torch.arange(inverse.numel(), device=inverse.device)
    return torch.full((count,), inverse.numel(), device=inverse.device).scatter_reduce(0, inverse, where, "amin")


@dataclass
class GNNInputs:
    """What the GNN reads of R states (any leading batch dims folded into R by :meth:`folded`).

    The candidate moves are the actor's only: the critic leaves them None."""

    position: torch.Tensor  # [R, N, 2] / the area's side
    slot: torch.Tensor  # [R, N, 1]
    waypoint: torch.Tensor  # [R, N]
    gain_db: torch.Tensor  # [R, N, K] each UAV's mean-channel gain to every user
    users: torch.Tensor  # [R, K, 3] x, y / the area's side, tier
    neighbours: torch.Tensor | None = None  # [R, N, D] the waypoint behind each move
    nb_position: torch.Tensor | None = None  # [R, N, D, 2]
    nb_gain_db: torch.Tensor | None = None  # [R, N, D, K]

    @classmethod
    def folded(cls, position, slot, waypoint, gain_db, users, neighbours=None, nb_position=None, nb_gain_db=None) -> tuple[torch.Size, GNNInputs]:
        """(the leading batch shape, the inputs with it folded into one row dim)."""
        lead = position.shape[:-2]

        def fold(x, tail):
            return None if x is None else x.reshape(-1, *x.shape[x.dim() - tail:])

        return lead, cls(fold(position, 2), fold(slot, 2), fold(waypoint, 1), fold(gain_db, 2), fold(users, 2),
                         fold(neighbours, 2), fold(nb_position, 3), fold(nb_gain_db, 3))

    @property
    def moves(self) -> tuple:
        return () if self.neighbours is None else (self.neighbours, self.nb_position, self.nb_gain_db)


class UAVUserGNN(nn.Module):
    """Embeddings of the UAVs ``[B, N, H]`` and of each UAV's candidate moves ``[B, N, D, H]``.

    Attention over users: score = <query, key_k> / sqrt(H) + f(edge_k), edge_k = (gain
    feature, distance) of that link, f linear; the message is the weighted values plus a
    projection of the weighted edge features. Equivariant in the UAVs (shared weights,
    symmetric means) unless ``agent_ids`` is set, invariant to the order of the users.
    """

    def __init__(self, hidden: int, horizon: int, num_waypoints: int, agent_ids: int = 0, coverage: bool = False):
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

    def heading(self, uav, x: GNNInputs, keys, values, distinct, snap):
        """(the UAVs' embeddings, a term added to every move's ``[B, N, D, H]`` or None): where to head
        beyond the moves in reach. The per-layout GNN sees only those: the UAVs as they are, nothing."""
        return uav, None

    def forward(self, x: GNNInputs):
        """``(uav [R, N, H], candidates [R, N, D, H])``; without candidate moves in ``x`` (the
        critic's inputs) ``(uav, None)``."""
        n, h = x.position.shape[1], self.hidden
        keys, values, distinct, snap = self.users_tower(x.users)
        views_of = self.coverage_views if self.coverage else self.waypoint_views
        views, which = views_of(keys, values, distinct, snap, x.waypoint, x.position, x.gain_db, *x.moves)
        here = views[which[..., 0]]  # [B, N, H]: what each UAV sees from where it is
        uav, towards = self.heading(self.embed_uavs(x.position, x.slot, here), x, keys, values, distinct, snap)
        if x.neighbours is None:
            return uav, None
        team = (uav.sum(1, keepdim=True) - uav) / max(n - 1, 1)
        move = x.nb_position - x.position.unsqueeze(2)  # [B, N, D, 2]
        move = move / move.norm(dim=-1, keepdim=True).amax(-2, keepdim=True).clamp_min(1e-6)
        # cand_out's first layer on [uav, cand, cand - here, team, move], written so that the
        # per-UAV part runs once per UAV and the waypoint part once per distinct view
        first = self.cand_out
        w = first.weight
        w_uav, w_cand, w_rel, w_team, w_move = w[:, :h], w[:, h:2 * h], w[:, 2 * h:3 * h], w[:, 3 * h:4 * h], w[:, 4 * h:]
        per_uav = nn.functional.linear(uav, w_uav) + nn.functional.linear(team, w_team, first.bias) - nn.functional.linear(here, w_rel)
        per_move = nn.functional.linear(views, w_cand + w_rel)[which[..., 1:]] + nn.functional.linear(move, w_move)
        if towards is not None:
            per_move = per_move + towards
        return uav, torch.tanh(per_uav.unsqueeze(2) + per_move)


class ActorHead(nn.Module):
    """Each UAV's logits over its moves ``[..., N, D]``, from the states' :data:`AGENT_IN` and users."""

    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn = gnn
        self.score = nn.Sequential(nn.LayerNorm(hidden), mlp(hidden, hidden, 1, out_gain=0.01))

    def forward(self, position, slot, waypoint, gain_db, neighbours, nb_position, nb_gain_db, users):
        lead, x = GNNInputs.folded(position, slot, waypoint, gain_db, users, neighbours, nb_position, nb_gain_db)
        _, cand = self.gnn(x)
        logits = self.score(cand).squeeze(-1)  # [B, N, D]
        return logits.view(*lead, *logits.shape[1:])


class CriticHead(nn.Module):
    """Centralised value of the team, the same for every agent ``[B, N, 1]``."""

    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn, self.value = gnn, mlp(2 * hidden, hidden, 1)
        self.register_buffer("bias_set", torch.tensor(False))  # the output bias starts at the first batch's mean return

    def forward(self, position, slot, waypoint, gain_db, users):
        lead, x = GNNInputs.folded(position, slot, waypoint, gain_db, users)
        uav, _ = self.gnn(x)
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


def ppo_loss_options(c: GNNACConfig) -> dict:
    """``ClipPPOLoss``'s options for ``algo`` (an L2 value loss; advantages normalised over the batch, not the agents)."""
    return dict(clip_epsilon=c.clip_epsilon, entropy_coeff=c.entropy_coef, critic_coeff=c.critic_coef, loss_critic_type="l2",
                normalize_advantage=True, normalize_advantage_exclude_dims=(-2,))


class GNNAC(ModuleLearner):
    """PPO on the GNN actor and critic (see the module's docstring)."""

    config_class = GNNACConfig
    logits_key, action_key = ("agents", "logits"), ("agents", "action")

    def __init__(self, cfg: GNNACConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        from torchrl.objectives.value import GAE

        torch.manual_seed(seed)  # network initialisation
        self.device = torch.device(cfg.device)
        # separate GNNs for actor and critic (no shared gradients between the two losses)
        self.actor_net = TensorDictModule(self.actor_head(), in_keys=self.actor_in_keys(), out_keys=[self.logits_key])
        # the critic reads no candidate moves, whose gains [B, T, N, D, K] are most of an observation
        self.critic = TensorDictModule(CriticHead(self.gnn(agent_id=False), cfg.hidden), in_keys=CRITIC_IN, out_keys=[("agents", "state_value")])
        self.actor, self.explore_policy, self.greedy = self.policies()
        self.explore_policy.to(self.device), self.greedy.to(self.device), self.critic.to(self.device)
        self.loss = self.ppo_loss()
        self.loss.set_keys(action=self.action_key, sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
                           reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"))
        # GAE's module (``gae`` runs it); deactivate_vmap: the network dedupes users and waypoints with
        # torch.unique, which vmap cannot batch
        self.advantage = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.critic, average_gae=False, deactivate_vmap=True)
        self.advantage.set_keys(value=("agents", "state_value"), reward=("agents", "reward"), done=("agents", "done"),
                                terminated=("agents", "terminated"), advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.loss.set_keys(advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.optimiser = torch.optim.Adam(self.actor_params + self.critic_params, lr=cfg.lr, eps=cfg.adam_eps)
        self.lr = cfg.lr

    # -- what the learner is made of (the generalist overrides these) --------------------------
    def gnn(self, agent_id: bool) -> UAVUserGNN:
        """A GNN over this environment's UAVs, waypoints and users; ``agent_id``: it reads the UAVs' ids (the actor's only)."""
        c, info = self.cfg, self.info
        return UAVUserGNN(c.hidden, info.horizon, info.num_waypoints, info.num_agents if agent_id else 0, c.coverage)

    def actor_head(self) -> nn.Module:
        # the critic's team value stays invariant in the UAVs: agent ids are the actor's only
        return ActorHead(self.gnn(agent_id=self.cfg.agent_id), self.cfg.hidden)

    def actor_in_keys(self) -> list:
        return [*AGENT_IN, "users"]

    def policies(self) -> tuple[TensorDictModuleBase, TensorDictModuleBase, TensorDictModuleBase]:
        """(the probabilistic actor PPO's loss reads, the exploring policy, the greedy one)."""
        from torchrl.modules import MaskedCategorical, ProbabilisticActor

        actor = ProbabilisticActor(
            self.actor_net, in_keys={"logits": self.logits_key, "mask": ("agents", "action_mask")}, out_keys=[self.action_key],
            distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
        )
        return actor, actor, TensorDictSequential(self.actor_net, GreedyFromLogits())

    def ppo_loss(self):
        from torchrl.objectives import ClipPPOLoss

        return ClipPPOLoss(self.actor, self.critic, **ppo_loss_options(self.cfg))

    def loss_keys(self) -> list:
        """What the loss reads of a batch, and nothing of "next" (the minibatches are gathers of these)."""
        return [*self.actor_net.in_keys, *self.critic.in_keys, ("agents", "action_mask"), self.action_key, ("agents", "action_log_prob"),
                ("agents", "advantage"), ("agents", "value_target")]

    # -- the Learner interface ----------------------------------------------------------------
    def env_options(self) -> dict:
        return {"user_features": True}

    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return on_device(self.explore_policy if explore else self.greedy, self.device)

    def set_progress(self, episodes_done: int) -> dict[str, float]:
        c = self.cfg
        frac = min(1.0, episodes_done / c.anneal_episodes)
        self.lr = c.lr * (1.0 - frac * (1.0 - c.lr_end))
        for group in self.optimiser.param_groups:
            group["lr"] = self.lr
        return {"lr": self.lr}

    def gae(self, batch: TensorDictBase) -> TensorDictBase:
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
            self.advantage(critic_view)
        for key in (("agents", "advantage"), ("agents", "value_target"), ("agents", "state_value")):
            batch.set(key, critic_view.get(key))
        return batch

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """PPO on B whole episodes ``[B, T]``; returns its diagnostics (:data:`PPO_DIAGNOSTICS`)."""
        batch = self.gae(batch.to(self.device))
        return self.ppo_epochs(batch.select(*self.loss_keys()).reshape(-1))

    def ppo_epochs(self, flat: TensorDictBase) -> dict[str, float]:
        """``algo.epochs`` passes of PPO over the rows ``flat``, in minibatches: the mean of every
        loss term and diagnostic the loss returns over the gradient steps, with the gradient norms."""
        c = self.cfg
        sums: dict[str, float] = {}
        steps = 0
        for _ in range(c.epochs):
            for mb in self.minibatches(flat):
                out = self.loss(mb)
                extra = [k for k in out.keys() if k.startswith("loss_") and k not in PPO_TERMS]
                loss = sum((out[k] for k in (*PPO_TERMS[1:], *extra)), out[PPO_TERMS[0]])
                self.optimiser.zero_grad()
                loss.backward()
                gn = torch.nn.utils.clip_grad_norm_(self.actor_params, c.grad_clip)
                cgn = torch.nn.utils.clip_grad_norm_(self.critic_params, c.critic_grad_clip)
                self.optimiser.step()
                for k, v in out.items():  # (ESS and the ratios' extremes left out: the clip fraction and KL say it)
                    if k not in ("ESS", "max_ratio", "mean_ratio"):
                        sums[k] = sums.get(k, 0.0) + float(v.detach().float().mean())
                sums["grad_norm"] = sums.get("grad_norm", 0.0) + float(gn)
                sums["critic_grad_norm"] = sums.get("critic_grad_norm", 0.0) + float(cgn)
                steps += 1
        return {k: v / steps for k, v in sums.items()}

    def minibatches(self, flat: TensorDictBase):
        """One pass over ``flat`` in a fresh random order, ``algo.minibatch_size`` rows at a time."""
        order = torch.randperm(flat.shape[0], generator=self.rng)
        for start in range(0, flat.shape[0], self.cfg.minibatch_size):
            yield flat[order[start:start + self.cfg.minibatch_size]]

    def state_dict(self) -> dict:
        return {**super().state_dict(), "loss": self.loss.state_dict(), "optimiser": self.optimiser.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.loss.load_state_dict(state["loss"])
        self.optimiser.load_state_dict(state["optimiser"])

