"""GVis&Comm-style actor-critic: a graph neural network over UAV and user nodes, PPO.

The original GVis&Comm (Zhang et al., IEEE TWC 2022) is value-based (a DRQN over a
heterogeneous GAT); the RA-QAGC paper calls it actor-critic and we follow the paper.

The graph of one slot: N UAV nodes and K user nodes. User -> UAV edges carry the
mean-channel gain in dB and the relative position; UAV -> UAV edges the relative
position. One attention round gathers the users into each UAV, one mean-aggregation
round mixes the UAVs. The actor is shared and decentralised: for every legal next
waypoint of a UAV it attends over the users again *from that waypoint* (its gains,
its relative position) and scores it from those features, so an action index means
nothing to it and the same network runs on any graph; the scores are the logits of a
``MaskedCategorical``. The critic is centralised: a permutation-invariant readout of
all UAV embeddings gives the team's value. Everything is dense batched torch on
``[B, N, K]`` (fixed-size bipartite graphs: no sparse library needed).

Trained with TorchRL's ``ClipPPOLoss`` and ``GAE`` on whole episodes of B
environments; the advantage is computed on the whole batch before minibatching.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.learners.base import EnvInfo, ModuleLearner, on_device

AGENT_IN = [("agents", k) for k in ("position", "slot", "user_gain_db", "neighbour_position", "neighbour_gain_db")]


@dataclass
class GNNACConfig:
    name: str = "gnn_ac"
    hidden: int = 64
    lr: float = 1e-3
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.001
    critic_coef: float = 0.5
    epochs: int = 4  # PPO passes over each batch of episodes
    minibatch_size: int = 500  # transitions (environment x slot) per gradient step
    reward_scale: float = 0.01
    grad_clip: float = 1.0
    device: str = "cpu"

    def validate(self, prefix: str = "algo") -> GNNACConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.hidden", self.hidden, 1, 4096)
        check_range(f"{prefix}.lr", self.lr, 0, 1, lo_open=True)
        check_range(f"{prefix}.gamma", self.gamma, 0, 1)
        check_range(f"{prefix}.gae_lambda", self.gae_lambda, 0, 1)
        check_range(f"{prefix}.clip_epsilon", self.clip_epsilon, 0, 1, lo_open=True)
        check_range(f"{prefix}.entropy_coef", self.entropy_coef, 0, 10)
        check_range(f"{prefix}.critic_coef", self.critic_coef, 0, 100)
        check_range(f"{prefix}.epochs", self.epochs, 1, 1000)
        check_range(f"{prefix}.minibatch_size", self.minibatch_size, 1, 10**7)
        check_range(f"{prefix}.reward_scale", self.reward_scale, 0, None, lo_open=True)
        check_range(f"{prefix}.grad_clip", self.grad_clip, 0, None, lo_open=True)
        check_choice(f"{prefix}.device", self.device, ["cpu", "cuda"])
        if self.device == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"{prefix}.device", "is cuda, but torch sees no CUDA device here: use algo.device=cpu")
        return self


def mlp(*sizes: int) -> nn.Sequential:
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


def gain_feature(gain_db: torch.Tensor) -> torch.Tensor:
    return (gain_db + 100.0) / 10.0  # ~[-1, 2] for -110..-80 dB


class UAVUserGNN(nn.Module):
    """Embeddings of the UAVs ``[B, N, H]`` and of each UAV's candidate moves ``[B, N, D, H]``.

    User -> UAV attention: score = <query, key_k> / sqrt(H) + f(edge_k), with edge_k =
    (gain in dB, distance) of that link; the message is the users' values plus the
    attention-weighted edge features. Cost is linear in users x links, so the same
    attention runs from every candidate waypoint. Equivariant in the UAVs (shared
    weights, symmetric mean over the others) and invariant to the order of the users.

    The per-link work is what dominates on wide graphs (``B N D K`` links, D = 55 on
    the RA-QAGC graph against 9 on the grid), so the link terms are written out rather
    than materialised: f is linear, a candidate's query is its UAV's (one query-key
    product per UAV, not per move) and the first layer of ``cand_out`` is split into
    its per-UAV and per-move parts. The function is the same as the plain form.
    """

    def __init__(self, hidden: int, horizon: int):
        super().__init__()
        h = hidden
        self.hidden, self.horizon, self.scale = h, horizon, h**-0.5
        self.uav_in = mlp(3, h, h)  # position, slot
        self.user_in = mlp(3, h, h)  # position, tier
        self.key, self.value = nn.Linear(h, h), nn.Linear(h, h)
        self.query, self.query_c = nn.Linear(h, h), nn.Linear(h, h)
        self.edge_score, self.edge_score_c = nn.Linear(2, 1), nn.Linear(2, 1)  # linear: it runs on every link (B N D K)
        self.edge_value, self.edge_value_c = nn.Linear(2, h), nn.Linear(2, h)
        self.uav_uav = mlp(2 * h + 2, h, h)  # [self, other, relative position]
        self.cand_out = mlp(3 * h + 2, h, h)  # [uav, users seen from the candidate, its score context, move vector]

    def attend(self, query, keys, values, gain, dist, edge_score, edge_value):
        """query [B, N, H] (one per UAV), keys/values [B, K, H], link features gain/dist
        [B, N, *D, K] -> [B, N, *D, H]: every row of a UAV's links shares its query."""
        b, n, h = query.shape
        k = keys.shape[1]
        extra = gain.dim() - 3  # 0 for the UAVs' own links, 1 for their candidate moves
        qk = torch.einsum("bnh,bkh->bnk", query, keys) * self.scale
        w_s = edge_score.weight[0]
        score = qk.view(b, n, *([1] * extra), k) + gain * w_s[0] + dist * w_s[1] + edge_score.bias[0]
        w = torch.softmax(score, -1)
        mixed = torch.einsum("bqk,bkh->bqh", w.reshape(b, -1, k), values).view(*w.shape[:-1], h)
        edge_mean = torch.stack([(w * gain).sum(-1), (w * dist).sum(-1)], -1)  # the weighted (gain, distance)
        return mixed + edge_value(edge_mean)

    @staticmethod
    def edges(gain_db, here, users):
        """(gain feature, distance / area) of every link from ``here`` [B, N, *D, 2] to the users [B, K, 3],
        each [B, N, *D, K]. Observations, not parameters: no gradient flows here."""
        b = here.shape[0]
        dist = torch.cdist(here.reshape(b, -1, 2), users[..., :2], compute_mode="donot_use_mm_for_euclid_dist")
        return gain_feature(gain_db), dist.view(*gain_db.shape)

    def forward(self, position, slot, gain_db, nb_position, nb_gain_db, users, candidates: bool = True):
        """``candidates=False`` skips the candidate moves (the critic needs the UAVs only): ``(uav, None)``."""
        b, n, _ = position.shape
        h = self.hidden
        uav = self.uav_in(torch.cat([position, slot.float() / self.horizon], -1))  # [B, N, H]
        usr = self.user_in(users)  # [B, K, H]
        keys, values = self.key(usr), self.value(usr)
        uav = uav + self.attend(self.query(uav), keys, values, *self.edges(gain_db, position, users), self.edge_score, self.edge_value)
        # UAV -> UAV: mean over the others of a message on the relative position
        pair = torch.cat(
            [uav.unsqueeze(2).expand(b, n, n, -1), uav.unsqueeze(1).expand(b, n, n, -1), position.unsqueeze(1) - position.unsqueeze(2)], -1
        )
        others = ~torch.eye(n, dtype=torch.bool, device=uav.device)
        uav = uav + (self.uav_uav(pair) * others.view(1, n, n, 1)).sum(2) / max(n - 1, 1)
        if not candidates:
            return uav, None
        # each candidate move, seen from its own waypoint: the users there, through the same kind of attention
        seen = self.attend(self.query_c(uav), keys, values, *self.edges(nb_gain_db, nb_position, users), self.edge_score_c, self.edge_value_c)
        # what the other UAVs are doing, from this UAV's point of view (already in uav), and the move itself
        team = (uav.sum(1, keepdim=True) - uav) / max(n - 1, 1)
        move = nb_position - position.unsqueeze(2)
        # cand_out's first layer on [uav, seen, team, move], split: the per-UAV half once per UAV
        first, rest = self.cand_out[0], self.cand_out[1:]
        wt = first.weight
        per_uav = nn.functional.linear(uav, wt[:, :h]) + nn.functional.linear(team, wt[:, 2 * h:3 * h], first.bias)
        per_move = nn.functional.linear(seen, wt[:, h:2 * h]) + nn.functional.linear(move, wt[:, 3 * h:])
        return uav, rest(per_uav.unsqueeze(2) + per_move)


def flat_inputs(position, slot, gain_db, nb_position, nb_gain_db, users):
    """Any leading batch dims (envs, slots) folded into one: (lead shape, inputs)."""
    lead = position.shape[:-2]
    tails = (2, 2, 2, 3, 3, 2)
    xs = (position, slot, gain_db, nb_position, nb_gain_db, users)
    return lead, [x.reshape(-1, *x.shape[x.dim() - t:]) for x, t in zip(xs, tails)]


class ActorHead(nn.Module):
    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn, self.score = gnn, mlp(hidden, hidden, 1)

    def forward(self, *inputs):
        lead, xs = flat_inputs(*inputs)
        _, cand = self.gnn(*xs)
        logits = self.score(cand).squeeze(-1)  # [B, N, D]
        return logits.view(*lead, *logits.shape[1:])


class CriticHead(nn.Module):
    """Centralised value of the team, the same for every agent ``[B, N, 1]``."""

    def __init__(self, gnn: UAVUserGNN, hidden: int):
        super().__init__()
        self.gnn, self.value = gnn, mlp(2 * hidden, hidden, 1)

    def forward(self, *inputs):
        lead, xs = flat_inputs(*inputs)
        uav, _ = self.gnn(*xs, candidates=False)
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
        # separate GNNs for actor and critic (no shared gradients between the two losses)
        self.actor_net = TensorDictModule(ActorHead(UAVUserGNN(cfg.hidden, info.horizon), cfg.hidden), in_keys=in_keys, out_keys=[("agents", "logits")])
        self.critic = TensorDictModule(CriticHead(UAVUserGNN(cfg.hidden, info.horizon), cfg.hidden), in_keys=in_keys, out_keys=[("agents", "state_value")])
        self.actor = ProbabilisticActor(
            self.actor_net, in_keys={"logits": ("agents", "logits"), "mask": ("agents", "action_mask")}, out_keys=[("agents", "action")],
            distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
        )
        self.greedy = TensorDictSequential(self.actor_net, GreedyFromLogits())
        self.actor.to(self.device), self.critic.to(self.device)
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coef,
                                critic_coeff=cfg.critic_coef, normalize_advantage=True, normalize_advantage_exclude_dims=(-2,))
        self.loss.set_keys(action=("agents", "action"), sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
                           reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"))
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.critic, average_gae=False)
        self.gae.set_keys(value=("agents", "state_value"), reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"),
                          advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.loss.set_keys(advantage=("agents", "advantage"), value_target=("agents", "value_target"))
        self.optimiser = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)

    def env_options(self) -> dict:
        return {"user_features": True}

    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return on_device(self.actor if explore else self.greedy, self.device)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """PPO on B whole episodes ``[B, T]``."""
        c = self.cfg
        batch = batch.to(self.device)
        nxt = batch.get("next")
        n = self.info.num_agents
        # the team's reward and episode ends, per agent (GAE runs on the agent dimension)
        nxt.set(("agents", "reward"), nxt.get(("agents", "reward")) * c.reward_scale)
        for key in ("done", "terminated"):
            nxt.set(("agents", key), nxt.get(key).unsqueeze(-2).expand(*nxt.get(key).shape[:-1], n, 1))
        with torch.no_grad():
            self.gae(batch)
        flat = batch.reshape(-1)
        stats = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "entropy": 0.0, "grad_norm": 0.0}
        steps = 0
        for _ in range(c.epochs):
            order = torch.randperm(flat.shape[0], generator=self.rng)
            for start in range(0, flat.shape[0], c.minibatch_size):
                mb = flat[order[start:start + c.minibatch_size]]
                out = self.loss(mb)
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self.optimiser.zero_grad()
                loss.backward()
                gn = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), c.grad_clip)
                self.optimiser.step()
                for k in ("loss_objective", "loss_critic", "loss_entropy", "entropy"):
                    stats[k] += float(out[k].detach())
                stats["grad_norm"] += float(gn)
                steps += 1
        return {k: v / steps for k, v in stats.items()}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "loss": self.loss.state_dict(), "optimiser": self.optimiser.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.loss.load_state_dict(state["loss"])
        self.optimiser.load_state_dict(state["optimiser"])
