"""VDN and QMIX: factorised value learners, one Q over each UAV's own D moves, mixed into the team's.

VDN (Sunehag et al., AAMAS 2018; ``algo.mixer=vdn``): Q_team(s, a_1..a_N) = sum_n Q(o_n, a_n),
trained end to end on the team reward, so each UAV's greedy move is the team's greedy
joint move under the decomposition. QMIX (Rashid et al., ICML 2018; ``algo.mixer=qmix``,
``+experiment=qmix``): Q_team = f_s(Q_1, .., Q_N), a mixing network whose non-negative
weights come from hypernetworks of the global state s (here every UAV's features side by
side), so it is monotonic in each Q_n and the greedy moves still agree. Their outputs grow as N x D, not D^N as the joint DQN's (``dqn``), so they
run on condensed graphs (D = dozens) and with many UAVs, where the joint DQN refuses.

What each UAV's (shared) network sees, ``LocalObservation``: its position and the slot,
its mean-channel gain feature to every user, the other UAVs' positions relative to it
(nearest first), and for each of its moves the ``features.move_features`` (gain change,
users it would newly serve beyond what the others give them now, the move vector,
legality), and with ``algo.agent_id`` a one-hot of its own index. It observes the slot, so
the horizon is terminal.

Built from TorchRL's pieces: ``QValueModule`` with the per-agent mask inside the network
(the target's max is over legal moves only), ``EGreedyModule`` over legal moves,
``VDNMixer`` or ``QMixer``, and ``QMixerLoss`` (TD(0), soft target), a ``TensorDictReplayBuffer``
holding the features (computed once per transition). Online, like ``dqn``: one slot of
B environments per batch, ``updates_per_round`` gradient steps every ``update_every``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn

from rl_uav.errors import check_choice, check_range
from rl_uav.learners.base import EnvInfo, on_device
from rl_uav.learners.replay import ReplayLearner, check_replay_fields
from rl_uav.learners.features import MOVE_FEATURES, agent_ids, gain_feature, move_features

OBS_KEYS = [("agents", "position"), ("agents", "slot"), ("agents", "action_mask"), ("agents", "user_gain_db"),
            ("agents", "neighbour_position"), ("agents", "neighbour_gain_db")]


@dataclass
class VDNConfig:
    name: str = "vdn"
    hidden: int = 128
    layers: int = 2
    lr: float = 1e-3
    gamma: float = 0.95
    n_step: int = 1  # rewards summed before bootstrapping (with gamma^n_step)
    batch_size: int = 256
    buffer_size: int = 20_000  # transitions (one per environment and slot)
    warmup_slots: int = 10
    update_every: int = 2  # slots between rounds of gradient steps
    updates_per_round: int = 1
    tau: float = 0.02  # SoftUpdate of the target network, per gradient step
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_episodes: int = 2500
    reward_scale: float = 0.01
    grad_clip: float = 10.0
    mixer: str = "vdn"  # vdn: the sum of the UAVs' values; qmix: a monotonic mixing network of the global state
    mixing_embed_dim: int = 32  # QMIX's mixing layer width
    # each UAV also sees a one-hot of its index (MAPPO's agent id). The Q network is shared, so
    # without it two UAVs on one waypoint have the same values, the same greedy move, and never part
    agent_id: bool = False
    # false: every input drawn from the gain table (the gain to each user, the moves' gain
    # change and newly-served users) is zero, so the UAV sees positions, slot and moves only.
    # The feature-worth study (docs/findings/cities.md): in a city the table is the textbook
    # model's, so this measures what the model-based feature is worth there and without a city
    gain_features: bool = True
    device: str = "cpu"

    def validate(self, prefix: str = "algo") -> VDNConfig:
        check_replay_fields(self, prefix)
        check_choice(f"{prefix}.mixer", self.mixer, ["vdn", "qmix"])
        check_range(f"{prefix}.mixing_embed_dim", self.mixing_embed_dim, 1, 4096)
        return self


class LocalObservation(nn.Module):
    """Each UAV's features ``[*B, N, F]`` from the group's observations."""

    def __init__(self, horizon: int, agent_ids: int = 0, gain_features: bool = True):
        super().__init__()
        self.horizon = horizon
        self.agent_ids = agent_ids  # N: a one-hot of the UAV's index is appended (0: none)
        self.gain_features = gain_features

    @staticmethod
    def size(num_agents: int, max_degree: int, num_users: int, agent_id: bool = False) -> int:
        return 3 + num_users + 2 * (num_agents - 1) + max_degree * MOVE_FEATURES + (num_agents if agent_id else 0)

    def forward(self, position, slot, mask, gain_db, nb_position, nb_gain_db):
        n = position.shape[-2]
        rel = position.unsqueeze(-3) - position.unsqueeze(-2)  # [*B, N, N, 2]: row n, the others relative to n
        others = rel[..., ~torch.eye(n, dtype=torch.bool, device=position.device), :].view(*rel.shape[:-3], n, n - 1, 2)
        order = others.norm(dim=-1).argsort(-1)  # nearest first: the same features whatever the UAVs' numbering
        others = others.gather(-2, order.unsqueeze(-1).expand_as(others))
        gains, moves = gain_feature(gain_db), move_features(position, gain_db, nb_position, nb_gain_db, mask)
        if not self.gain_features:  # the ablation: the same input size, nothing of the gain table in it
            gains = torch.zeros_like(gains)
            moves = torch.cat([moves[..., :2], torch.zeros_like(moves[..., 2:5]), moves[..., 5:]], -1)
        parts = [position, slot.float() / self.horizon, gains, others.flatten(-2), moves.flatten(-2)]
        if self.agent_ids:
            parts.append(agent_ids(position, self.agent_ids))
        return torch.cat(parts, -1)


class StateMixer(nn.Module):
    """QMIX's mixer on the global state: every UAV's features ``[*B, N, F]`` side by side."""

    def __init__(self, num_agents: int, n_features: int, embed_dim: int, device):
        super().__init__()
        from torchrl.modules import QMixer

        self.qmix = QMixer(state_shape=(num_agents * n_features,), mixing_embed_dim=embed_dim, n_agents=num_agents, device=device)

    def forward(self, chosen_action_value, features):
        return self.qmix(chosen_action_value, features.flatten(-2))


class VDN(ReplayLearner):
    config_class = VDNConfig

    def __init__(self, cfg: VDNConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
        from torchrl.data.replay_buffers import RandomSampler
        from torchrl.modules import MLP, EGreedyModule, QValueModule, VDNMixer
        self.device = torch.device(cfg.device)
        torch.manual_seed(seed)  # network initialisation
        n, d = info.num_agents, info.max_degree
        spec = Categorical(d)  # one agent's move (the modules read the agents' batch dims from the data)
        self.features = TensorDictModule(LocalObservation(info.horizon, n if cfg.agent_id else 0, cfg.gain_features), in_keys=OBS_KEYS,
                                         out_keys=[("agents", "vdn_features")])
        n_in = LocalObservation.size(n, d, info.num_users, cfg.agent_id)
        self.q_net = TensorDictSequential(
            TensorDictModule(MLP(in_features=n_in, out_features=d, num_cells=[cfg.hidden] * cfg.layers, activation_class=nn.ReLU),
                             in_keys=[("agents", "vdn_features")], out_keys=[("agents", "action_value")]),
            QValueModule(action_space=None, spec=spec, action_value_key=("agents", "action_value"), action_mask_key=("agents", "action_mask"),
                         out_keys=[("agents", "action"), ("agents", "action_value"), ("agents", "chosen_action_value")]),
        ).to(self.device)
        self.value_net = TensorDictSequential(self.features, self.q_net)
        self.egreedy = EGreedyModule(spec, eps_init=cfg.eps_start, eps_end=cfg.eps_end, annealing_num_steps=1,
                                     action_key=("agents", "action"), action_mask_key=("agents", "action_mask")).to(self.device)
        if cfg.mixer == "qmix":
            self.mixer = TensorDictModule(StateMixer(n, n_in, cfg.mixing_embed_dim, self.device),
                                          in_keys=[("agents", "chosen_action_value"), ("agents", "vdn_features")], out_keys=["chosen_action_value"])
        else:
            self.mixer = TensorDictModule(VDNMixer(n_agents=n, device=self.device), in_keys=[("agents", "chosen_action_value")],
                                          out_keys=["chosen_action_value"])
        self.spec = spec
        self.make_loss()
        self.state_keys, self.action_key = [("agents", "vdn_features"), ("agents", "action_mask")], ("agents", "action")
        self.buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), sampler=RandomSampler(), batch_size=cfg.batch_size)

    @property
    def trained_modules(self) -> list[TensorDictModule]:
        return [self.q_net[0], self.mixer]

    def make_loss(self) -> None:
        from torchrl.objectives import SoftUpdate, ValueEstimators
        from torchrl.objectives.multiagent import QMixerLoss

        self.loss = QMixerLoss(self.q_net, self.mixer, delay_value=True, action_space=self.spec)
        self.loss.set_keys(action_value=("agents", "action_value"), local_value=("agents", "chosen_action_value"),
                           global_value="chosen_action_value", action=("agents", "action"), reward="reward", done="done",
                           terminated="terminated")
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=self.bootstrap_gamma)
        self.target_update = SoftUpdate(self.loss, tau=self.cfg.tau)
        self.optimiser = torch.optim.Adam(self.loss.parameters(), lr=self.cfg.lr, foreach=True)

    # -- what the loop and the environment need ------------------------------------
    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return on_device(TensorDictSequential(self.value_net, self.egreedy) if explore else self.value_net, self.device)

    def team_value(self, td: TensorDictBase) -> torch.Tensor:
        """The mixed value of the moves in ``td`` (``("agents", "action")``) ``[*B]``: VDN's sum over UAVs, or QMIX's mixing."""
        out = self.q_net(td.clone())
        local = out.get(("agents", "action_value")).gather(-1, td.get(("agents", "action")).unsqueeze(-1))
        out.set(("agents", "chosen_action_value"), local)
        return self.mixer(out).get("chosen_action_value").squeeze(-1)
