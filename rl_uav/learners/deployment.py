"""The fleet's deployment as one action (the generalist's ``algo.action=deployment``).

A generalist that sees a new user layout every episode must decide where the whole fleet
belongs. With moves or per-UAV targets each UAV decides for itself and only attention lets
them share the map out. Here the actor picks the deployment of the fleet, a set of N
waypoints, one pick at a time, each pick conditioned on the ones before it (the
autoregressive decoding of the Multi-Agent Transformer, Wen et al. 2022), from what the
users look like around every waypoint. The picks are then assigned to the UAVs by the
fewest total hops and each UAV flies the first hop of a fewest-hop path to its own
(:class:`AssignPicks`, then :class:`FlyTowards`), re-assigned every slot.

* **Waypoint features** (:func:`waypoint_features`): the share of users, and of priority
  users, within 8 radii of each waypoint, and 4 Gaussian kernel densities of each: counts,
  which attention (a mean) cannot make.
* **Encoder**: a pre-norm transformer over the waypoints of each distinct layout, once per
  layout of a batch: every waypoint can compare itself with the rest of the map.
* **Picks** enter after the encoder ("light" conditioning): each waypoint attends over the
  picks already made and reads its distance to the nearest of them, so a pick costs one
  ``[M, H]`` pass per distinct (layout, picks so far), not an encoder pass.
* **Log-probability**: pick k is a categorical over the waypoints not yet picked; PPO's ratio
  is taken per pick, with the team's advantage (as MAT's PPO does), so ``("agents", "deployment_pick")``
  holds the picks in order along the agents' dimension (pick k need not be UAV k's target).

The picks do not depend on where the UAVs are or on the slot: a deployment is a function of
the layout, and greedy decoding flies one fixed deployment all episode.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from rl_uav.condensation.graph import assign_targets
from rl_uav.learners.features import distinct_rows

RADII = (0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.45, 0.7)  # fractions of the area's side
BANDWIDTHS = (0.05, 0.1, 0.2, 0.4)
NUM_FEATURES = 2 * len(RADII) + 2 * len(BANDWIDTHS)


def waypoint_features(users: torch.Tensor, priority: torch.Tensor, waypoints: torch.Tensor) -> torch.Tensor:
    """What every waypoint ``[M, 2]`` sees of each layout's users ``[L, K, 2]`` (all in area sides):
    the shares of users and of priority users within each radius (strictly), and their kernel
    densities, ``[L, M, F]``. ``priority`` is the tier of every user, ``[K]`` or one row per layout
    ``[L, K]`` (1 = priority)."""
    return features_at_distances(waypoint_distances(users, waypoints), priority)


def waypoint_distances(users: torch.Tensor, waypoints: torch.Tensor) -> torch.Tensor:
    """``[L, M, K]``: every waypoint's ``[M, 2]`` distance to each user of each layout ``[L, K, 2]``."""
    return torch.cdist(waypoints.expand(users.shape[0], -1, -1), users)


def features_at_distances(dist: torch.Tensor, priority: torch.Tensor) -> torch.Tensor:
    """:func:`waypoint_features` from the waypoints' distances to the users ``[L, M, K]``."""
    # strictly within: gnn_ac's users_near (the map of algo.global_view) counts a user on the circle;
    # these counts are the deployment probe's (experiments/predict_deployment.py), whose runs are reported
    dist = dist.unsqueeze(-1)  # [L, M, K, 1]
    near = (dist < dist.new_tensor(RADII)).float()
    density = torch.exp(-((dist / dist.new_tensor(BANDWIDTHS)) ** 2))
    prio = priority.to(dist.dtype).expand(dist.shape[0], -1).view(dist.shape[0], 1, -1, 1)
    return torch.cat([near.mean(2), (near * prio).mean(2), density.mean(2), (density * prio).mean(2)], -1)


class DeploymentHead(nn.Module):
    """Logits of every pick of the deployment over the map, given the picks before it."""

    def __init__(self, waypoint_position: torch.Tensor, hidden: int, layers: int):
        super().__init__()
        h = hidden
        self.register_buffer("waypoints", waypoint_position.clone().float())  # [M, 2], in area sides
        self.register_buffer("between", torch.cdist(self.waypoints, self.waypoints))  # [M, M]
        self.inputs = nn.Sequential(nn.Linear(2 + NUM_FEATURES, h), nn.ReLU(), nn.Linear(h, h))
        layer = nn.TransformerEncoderLayer(h, 4 if h % 4 == 0 else 1, 2 * h, dropout=0.0, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)  # dropout 0: seeded runs repeat
        self.chosen_q, self.chosen_k, self.chosen_v = (nn.Linear(h, h) for _ in range(3))
        self.near_chosen = nn.Linear(1, h)
        self.score = nn.Sequential(nn.LayerNorm(h), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, 1))
        nn.init.orthogonal_(self.score[-1].weight, 0.01)  # a near-uniform first policy, with a live gradient
        nn.init.zeros_(self.score[-1].bias)
        self.scale = h**-0.5

    def encode(self, users: torch.Tensor):
        """(each distinct layout's waypoint embeddings ``[U, M, H]`` with their queries, keys and
        values for the picks, the layout of every row ``[R]``), from ``users`` [R, K, 3]."""
        distinct, layout = distinct_rows(users)
        features = features_at_distances(waypoint_distances(distinct[..., :2], self.waypoints), distinct[..., 2])
        xy = self.waypoints.expand(distinct.shape[0], -1, -1)
        # the features are shares of at most 1: x10 brings the small radii's to order one
        x = self.encoder(self.inputs(torch.cat([xy, 10 * features], -1)))
        return (x, self.chosen_q(x), self.chosen_k(x), self.chosen_v(x)), layout

    def next_pick(self, encoded, layout: torch.Tensor, chosen: torch.Tensor) -> torch.Tensor:
        """Logits ``[R, M]`` of the next pick of rows whose layouts are ``layout`` [R] (indices into
        ``encoded``) and whose picks so far are ``chosen`` [R, J]; none of those can be picked again."""
        x, q, k, v = encoded
        r, j = chosen.shape
        m = self.waypoints.shape[0]
        x = x[layout]  # [R, M, H]
        if j == 0:  # the first pick: no message, every waypoint "far" from the picks (2 > the diagonal)
            return self.score(x + self.near_chosen(x.new_full((1, 1, 1), 2.0))).squeeze(-1)
        # every waypoint's score for each pick made, gathered (never the [R, M, M] of all pairs)
        rows = layout.view(r, 1)
        w = torch.softmax(torch.bmm(q[layout], k[rows, chosen].transpose(1, 2)) * self.scale, -1)  # [R, M, J]
        nearest = self.between[:, chosen].permute(1, 0, 2).amin(-1, keepdim=True)  # [R, M, 1]
        logits = self.score(x + torch.bmm(w, v[rows, chosen]) + self.near_chosen(nearest)).squeeze(-1)
        taken = torch.zeros(r, m, dtype=torch.bool, device=chosen.device).scatter_(1, chosen, True)
        return logits.masked_fill(taken, float("-inf"))

    def conditioned(self, encoded, layout: torch.Tensor, chosen: torch.Tensor) -> torch.Tensor:
        """:meth:`next_pick` once per distinct (layout, set of picks so far) of the rows, gathered.

        The next pick reads the picks made as a set (attention and a minimum), so rows of one
        layout whose picks so far are the same set share it: of PPO's minibatch of 500 rows that
        are 50 slots of a few layouts, teacher-forced, only a few dozen differ."""
        key = torch.cat([layout.unsqueeze(-1), chosen.sort(-1).values], -1)  # sorted: the set, in one order
        distinct, inverse = torch.unique(key, dim=0, return_inverse=True)
        return self.next_pick(encoded, distinct[:, 0], distinct[:, 1:])[inverse]

    def forward(self, users: torch.Tensor, picks: torch.Tensor) -> torch.Tensor:
        """PPO's pass: the logits of every pick of ``picks`` [..., N] given the ones before it,
        ``[..., N, M]``, for the layouts ``users`` [..., K, 3]."""
        lead, n = picks.shape[:-1], picks.shape[-1]
        flat_users, flat_picks = users.reshape(-1, *users.shape[-2:]), picks.reshape(-1, n)
        encoded, layout = self.encode(flat_users)
        # pick i given picks 0..i-1: the fleet's N picks (3 or so), each a batched pass
        return torch.stack([self.conditioned(encoded, layout, flat_picks[:, :i]) for i in range(n)], 1).reshape(*lead, n, -1)

    def decode(self, users: torch.Tensor, num_picks: int, greedy: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """(a deployment ``[..., N]``, each pick's log-probability ``[..., N]``): picked one at a time,
        sampled, or the best waypoint left if ``greedy``. The encoder runs once for all N picks."""
        lead = users.shape[:-2]
        flat = users.reshape(-1, *users.shape[-2:])
        encoded, layout = self.encode(flat)
        picks = torch.zeros(flat.shape[0], 0, dtype=torch.long, device=users.device)
        log_probs = []
        for _ in range(num_picks):  # pick i needs picks 0..i-1: no batching removes this loop
            logits = self.conditioned(encoded, layout, picks)
            dist = torch.distributions.Categorical(logits=logits)
            pick = logits.argmax(-1) if greedy else dist.sample()
            log_probs.append(dist.log_prob(pick))
            picks = torch.cat([picks, pick.unsqueeze(-1)], -1)
        return picks.view(*lead, num_picks), torch.stack(log_probs, -1).view(*lead, num_picks)


class SampleDeployment(TensorDictModuleBase):
    """Collection: a deployment sampled pick by pick, ``("agents", "deployment_pick")``, with the
    log-probability of each pick ``("agents", "action_log_prob")``; ``greedy``: the best picks."""

    in_keys = ["users"]
    out_keys = [("agents", "deployment_pick"), ("agents", "action_log_prob")]

    def __init__(self, head: DeploymentHead, num_picks: int, greedy: bool):
        super().__init__()
        self.head, self.num_picks, self.greedy = head, num_picks, greedy

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        picks, log_prob = self.head.decode(td.get("users"), self.num_picks, self.greedy)
        td.set(("agents", "deployment_pick"), picks)
        td.set(("agents", "action_log_prob"), log_prob)
        return td


class AssignPicks(TensorDictModuleBase):
    """Each UAV's ``("agents", "target")``: the deployment's picks assigned to the UAVs where they
    are (``("agents", "waypoint")``) with the fewest total hops, every slot."""

    in_keys = [("agents", "deployment_pick"), ("agents", "waypoint")]
    out_keys = [("agents", "target")]

    def __init__(self, hops: torch.Tensor):
        super().__init__()
        self.register_buffer("hops", hops.clone())

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        picks, here = td.get(("agents", "deployment_pick")), td.get(("agents", "waypoint"))
        n = here.shape[-1]
        target = assign_targets(here.reshape(-1, n), picks.reshape(-1, n), self.hops)
        td.set(("agents", "target"), target.view(here.shape))
        return td


def deployment_cross_entropy(logits: torch.Tensor, picks: torch.Tensor, teacher: torch.Tensor) -> tuple[torch.Tensor, float]:
    """(the mean cross-entropy of every pick to the teacher's waypoints not yet picked, the share
    of greedy picks that are one of them), from the logits ``[R, N, M]`` of the picks ``[R, N]`` and
    the teacher's deployment ``teacher`` [R, N] (its targets, any order). Each of the teacher's
    waypoints left is as good a next pick as another, so the label is uniform over them."""
    m = logits.shape[-1]
    chosen = torch.nn.functional.one_hot(picks, m).bool()  # [R, N, M]
    before = (chosen.cumsum(1) - chosen.long()).bool()  # the picks before each
    left = torch.zeros_like(chosen[:, 0]).scatter_(1, teacher, True).unsqueeze(1) & ~before  # [R, N, M]
    logp = logits.log_softmax(-1).masked_fill(~left, 0.0)
    cross_entropy = -(logp.sum(-1) / left.sum(-1).clamp_min(1)).mean()
    agreement = float(left.gather(-1, logits.argmax(-1, keepdim=True)).float().mean())
    return cross_entropy, agreement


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


def teacher_forced(teacher: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """The teacher's deployment ``[R, N]`` in a random order per row: as picks, every pick q then
    sees q of the teacher's waypoints and is labelled with the rest (every prefix length at once)."""
    order = torch.rand(teacher.shape, generator=generator).argsort(-1)
    return teacher.gather(-1, order.to(teacher.device))
