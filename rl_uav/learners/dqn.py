"""JUTAP-style centralised deep Q-network over the joint move of all UAVs.

JUTAP (arXiv 2603.22127) publishes no MDP details; what we assume, stated once:

* one controller sees every UAV's position, the slot and the users (their positions,
  tier and each UAV's mean-channel gain in dB to each of them, ``user_features``);
* its action is the joint move of all N UAVs: the product of each UAV's padded
  neighbour list, D^N entries (9^3 = 729 on the 100 m grid), with the joint mask
  the outer AND of the per-agent masks (joint index = sum_n a_n D^(N-1-n));
* its reward is the paper's global utility T (scaled by ``reward_scale`` for the
  regression), discounted by gamma; it observes the slot, so the horizon is terminal
  (nothing is bootstrapped past it);
* besides the absolute gains it sees what every UAV's every move would change
  (``features.move_features``: gain change, users newly served, the move vector).

Built from TorchRL's pieces: the joint mask is computed *inside* the value network
(so the double-DQN target maxes over legal joint moves only, on the next state too),
``QValueModule`` + ``EGreedyModule`` over legal joint actions, ``DQNLoss`` with
``double_dqn`` and a ``SoftUpdate`` target, a ``TensorDictReplayBuffer``, and a
dueling head (Wang et al. 2016: V(s) + A(s, a) - the mean of A over the legal joint
moves). It learns online: one slot of B environments per batch, and every
``update_every`` slots ``updates_per_round`` gradient steps on ``batch_size`` samples
(the replay ratio: batch_size x updates_per_round / (B x update_every) samples per
transition).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn

from rl_uav.errors import ConfigError, check_range
from rl_uav.learners.base import EnvInfo, on_device
from rl_uav.learners.replay import ReplayLearner, check_replay_fields
from rl_uav.learners.features import MOVE_FEATURES, gain_feature, move_features

OBS_KEYS = [("agents", "position"), ("agents", "slot"), ("agents", "action_mask"), ("agents", "user_gain_db"),
            ("agents", "neighbour_position"), ("agents", "neighbour_gain_db"), "users"]


@dataclass
class DQNConfig:
    name: str = "dqn"
    hidden: int = 256
    layers: int = 2
    dueling: bool = True
    lr: float = 2.5e-4
    gamma: float = 0.95
    n_step: int = 1  # rewards summed before bootstrapping (with gamma^n_step)
    batch_size: int = 128
    buffer_size: int = 20_000  # transitions (one per environment and slot)
    warmup_slots: int = 10  # slots of B environments collected before the first update
    update_every: int = 1  # slots between rounds of gradient steps
    updates_per_round: int = 1
    tau: float = 0.01  # SoftUpdate of the target network
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_episodes: int = 2500
    reward_scale: float = 0.01  # utility [Mbps] x this = the regression target's reward
    grad_clip: float = 10.0
    max_joint_actions: int = 4096  # D^N above this is refused (a condensed graph's D is dozens)
    device: str = "cpu"

    def validate(self, prefix: str = "algo") -> DQNConfig:
        check_replay_fields(self, prefix)
        check_range(f"{prefix}.max_joint_actions", self.max_joint_actions, 1, 10**7)
        return self


class JointObservation(nn.Module):
    """The controller's view and the joint mask, from the per-agent observations.

    in:  positions [B, N, 2], slot [B, N, 1], masks [B, N, D], gains [B, N, K] dB,
         the moves' positions [B, N, D, 2] and gains [B, N, D, K] dB, users [B, K, 3]
    out: features [B, F], joint mask [B, D^N]
    """

    def __init__(self, num_agents: int, max_degree: int, horizon: int):
        super().__init__()
        self.horizon = horizon
        # digits[j, n] = the move of agent n in joint action j (agent 0 most significant)
        grids = torch.meshgrid(*[torch.arange(max_degree)] * num_agents, indexing="ij")
        self.register_buffer("digits", torch.stack([g.reshape(-1) for g in grids], -1), persistent=False)
        self.register_buffer("agents", torch.arange(num_agents), persistent=False)

    @staticmethod
    def size(num_agents: int, max_degree: int, num_users: int) -> int:
        return 2 * num_agents + 1 + num_agents * num_users + 3 * num_users + num_agents * max_degree * MOVE_FEATURES

    def forward(self, position, slot, mask, gain_db, nb_position, nb_gain_db, users):
        b = position.shape[:-2]
        features = torch.cat(
            [
                position.flatten(-2),
                slot[..., 0, :].float() / self.horizon,
                gain_feature(gain_db).flatten(-2),
                users.flatten(-2),
                move_features(position, gain_db, nb_position, nb_gain_db, mask).flatten(-3),
            ],
            -1,
        )
        joint_mask = mask[..., self.agents, self.digits].all(-1)  # [B, D^N, N] -> [B, D^N]
        return features, joint_mask.view(*b, -1)


class DuelingHead(nn.Module):
    """Q(s, a) = V(s) + A(s, a) - mean of A(s, .) over the legal actions (a shared MLP trunk)."""

    leading_dims_are_batch = True  # (its ops act on the last dim: runs stack as its rows, ``replay_runs``)

    def __init__(self, n_features: int, n_actions: int, hidden: int, layers: int):
        super().__init__()
        from torchrl.modules import MLP

        self.trunk = MLP(in_features=n_features, out_features=hidden, num_cells=[hidden] * (layers - 1), activation_class=nn.ReLU,
                         activate_last_layer=True)
        self.value, self.advantage = nn.Linear(hidden, 1), nn.Linear(hidden, n_actions)

    def forward(self, features, mask):
        z = self.trunk(features)
        adv = self.advantage(z)
        legal = mask.to(adv.dtype)
        mean_adv = (adv * legal).sum(-1, keepdim=True) / legal.sum(-1, keepdim=True).clamp_min(1.0)
        return self.value(z) + adv - mean_adv


class DecodeJointAction(TensorDictModuleBase):
    """Writes each agent's move ``("agents", "action")`` from ``"joint_action"``."""

    in_keys = ["joint_action"]
    out_keys = [("agents", "action")]

    def __init__(self, digits: torch.Tensor):
        super().__init__()
        self.register_buffer("digits", digits, persistent=False)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(("agents", "action"), self.digits[tensordict.get("joint_action")])
        return tensordict


class DQN(ReplayLearner):
    config_class = DQNConfig

    def __init__(self, cfg: DQNConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
        from torchrl.data.replay_buffers import RandomSampler
        from torchrl.modules import MLP, EGreedyModule, QValueModule

        n_joint = info.max_degree**info.num_agents
        if n_joint > cfg.max_joint_actions:
            raise ConfigError(
                "algo.max_joint_actions",
                f"is {cfg.max_joint_actions}, but this graph's joint action space is D^N = {info.max_degree}^{info.num_agents} = {n_joint}; "
                "use graph=grid_coarse (D = 9) or raise the limit",
            )
        self.device = torch.device(cfg.device)
        torch.manual_seed(seed)  # network initialisation
        self.joint = JointObservation(info.num_agents, info.max_degree, info.horizon)
        n_features = JointObservation.size(info.num_agents, info.max_degree, info.num_users)
        spec = Categorical(n_joint)
        if cfg.dueling:
            head = TensorDictModule(DuelingHead(n_features, n_joint, cfg.hidden, cfg.layers), in_keys=["dqn_features", "joint_mask"],
                                    out_keys=["action_value"])
        else:
            head = TensorDictModule(MLP(in_features=n_features, out_features=n_joint, num_cells=[cfg.hidden] * cfg.layers, activation_class=nn.ReLU),
                                    in_keys=["dqn_features"], out_keys=["action_value"])
        self.value_net = TensorDictSequential(
            TensorDictModule(self.joint, in_keys=OBS_KEYS, out_keys=["dqn_features", "joint_mask"]),
            head,
            QValueModule(
                action_space="categorical", spec=spec, action_mask_key="joint_mask",
                out_keys=["joint_action", "action_value", "chosen_action_value"],
            ),
        ).to(self.device)
        self.egreedy = EGreedyModule(spec, eps_init=cfg.eps_start, eps_end=cfg.eps_end, annealing_num_steps=1,
                                     action_key="joint_action", action_mask_key="joint_mask").to(self.device)
        self.decode = DecodeJointAction(self.joint.digits).to(self.device)
        # the loss starts from the stored features: they are computed once per transition, when it
        # enters the buffer, not in each of the three passes (online s, online s', target s') per update
        self.q_net = TensorDictSequential(self.value_net[1], self.value_net[2])
        self.features = self.value_net[0]
        self.spec = spec
        self.make_loss()
        self.state_keys, self.action_key = ["dqn_features", "joint_mask"], "joint_action"
        self.buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), sampler=RandomSampler(), batch_size=cfg.batch_size)

    @property
    def trained_modules(self) -> list[TensorDictModule]:
        return [self.q_net[0]]

    def make_loss(self) -> None:
        from torchrl.objectives import DQNLoss, SoftUpdate

        self.loss = DQNLoss(self.q_net, action_space=self.spec, double_dqn=True, delay_value=True)
        self.loss.set_keys(action="joint_action", reward="reward", done="done", terminated="terminated")
        self.loss.make_value_estimator(gamma=self.bootstrap_gamma)
        self.target_update = SoftUpdate(self.loss, tau=self.cfg.tau)
        self.optimiser = torch.optim.Adam(self.loss.parameters(), lr=self.cfg.lr, foreach=True)

    # -- what the loop and the environment need ------------------------------------
    def as_module(self, explore: bool) -> TensorDictModuleBase:
        module = TensorDictSequential(self.value_net, self.egreedy, self.decode) if explore else TensorDictSequential(self.value_net, self.decode)
        return on_device(module, self.device)
