"""MAPPO and IPPO, written as TorchRL's multi-agent recipe writes them.

TorchRL's ``sota-implementations/multiagent/mappo_ippo.py`` trains both algorithms from one
script: a ``MultiAgentMLP`` actor with parameters shared by the agents, a ``MultiAgentMLP``
critic that reads every agent's observation (``centralised``: MAPPO) or its own agent's only
(IPPO), ``ClipPPOLoss`` with ``GAE`` advantages computed on the whole batch, then minibatch
epochs over it. This file is that recipe as an rl_uav ``Learner``; what the UAV task changes:

* **Observation**: each UAV's flat float vector ``[x, y, slot / horizon, action mask (D)]``
  (the env's ``("agents", "observation")``, :func:`rl_uav.envs.graph_env.flat_observation`). It is what the recipe's networks read; the UAV does not see the
  users, so the policy is a map of one layout (where to fly from here, at this slot), as
  tabular IQL's is.
* **Moves**: the actor's D outputs per UAV are the logits of a ``MaskedCategorical`` over the
  legal moves (``("agents", "action_mask")``), sampled by ``ProbabilisticActor`` while
  training; the greedy policy is the distribution's mode (the best legal move).
* **Whole episodes**: the learner sees the slot, so the horizon is terminal for it (V after
  the last slot is zero, not bootstrapped), and each batch is B complete episodes
  (``slots_per_batch`` = the horizon). The shared reward is per agent, ``[B, T, N, 1]``; the
  root done and terminated are expanded to the agent dimension as the recipe's
  ``DoneTransform`` does, so GAE runs per agent.
* **Agent ids** (``algo.agent_id``, on by default): the observation also carries a one-hot of
  the UAV's index, as MAPPO's paper gives a shared actor. Without it every UAV learns the same
  map and they stack on the best spot (the held-out sweep, experiments/results/sweep_mappo).
* ``algo.centralised_critic`` picks the scheme: ``true`` is MAPPO (``+experiment=mappo``),
  ``false`` IPPO (``+experiment=ippo``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range
from rl_uav.learners.base import EnvInfo, ModuleLearner, on_device
from rl_uav.learners.features import agent_ids

OBSERVATION = ("agents", "observation")  # the env's flat float observation (GraphEnv.flat_observation)
POLICY_INPUT = ("agents", "policy_input")  # what the networks read: the observation [+ the UAV's one-hot]


@dataclass
class MAPPOConfig:
    name: str = "mappo"
    centralised_critic: bool = True  # MAPPO; false: IPPO (each UAV's value from its own observation)
    share_params: bool = True  # one actor (and one critic) for all UAVs, as the recipe's default
    # the networks also read a one-hot of each UAV's index (MAPPO's agent id). With a shared actor
    # that reads its own UAV only, every UAV otherwise learns the same map of where to fly, so they
    # all head for the one best spot and, once together, never part (tuned: on, experiments/results/sweep_mappo)
    agent_id: bool = True
    hidden: int = 256  # the recipe's num_cells
    depth: int = 2  # hidden layers of each MultiAgentMLP
    lr: float = 1e-3  # constant, as the recipe's (tuned with entropy_coef: experiments/results/sweep_mappo)
    gamma: float = 0.95
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    critic_coef: float = 1.0
    loss_critic_type: str = "smooth_l1"
    normalize_advantage: bool = True  # over the batch and the slots, per agent (the agent dim excluded)
    epochs: int = 4  # PPO passes over each batch of B whole episodes
    minibatch_size: int = 250  # transitions (environment x slot) per gradient step
    max_grad_norm: float = 40.0  # of all parameters together, as the recipe clips
    reward_scale: float = 0.01  # the reward in weighted Mbps, scaled before GAE
    device: str = "cpu"

    def validate(self, prefix: str = "algo") -> MAPPOConfig:
        check_finite_fields(self, prefix)
        for field in ("centralised_critic", "share_params", "agent_id", "normalize_advantage"):
            if not isinstance(getattr(self, field), bool):
                raise ConfigError(f"{prefix}.{field}", "must be true or false", getattr(self, field))
        check_range(f"{prefix}.hidden", self.hidden, 1, 4096)
        check_range(f"{prefix}.depth", self.depth, 0, 16)
        check_range(f"{prefix}.lr", self.lr, 0, 1, lo_open=True)
        check_range(f"{prefix}.gamma", self.gamma, 0, 1)
        check_range(f"{prefix}.gae_lambda", self.gae_lambda, 0, 1)
        check_range(f"{prefix}.clip_epsilon", self.clip_epsilon, 0, 1, lo_open=True)
        check_range(f"{prefix}.entropy_coef", self.entropy_coef, 0, 10)
        check_range(f"{prefix}.critic_coef", self.critic_coef, 0, 100)
        check_choice(f"{prefix}.loss_critic_type", self.loss_critic_type, ["l1", "l2", "smooth_l1"])
        check_range(f"{prefix}.epochs", self.epochs, 1, 1000)
        check_range(f"{prefix}.minibatch_size", self.minibatch_size, 1, 10**7)
        check_range(f"{prefix}.max_grad_norm", self.max_grad_norm, 0, None, lo_open=True)
        check_range(f"{prefix}.reward_scale", self.reward_scale, 0, None, lo_open=True)
        check_choice(f"{prefix}.device", self.device, ["cpu", "cuda"])
        if self.device == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"{prefix}.device", "is cuda, but torch sees no CUDA device here: use algo.device=cpu")
        return self


class FlatObservation(TensorDictModuleBase):
    """Writes the env's ``("agents", "observation")`` under ``("agents", "policy_input")`` for the
    networks, with the one-hot of each UAV's index after it when ``num_agent_ids`` (``algo.agent_id``)."""

    in_keys = [OBSERVATION]
    out_keys = [POLICY_INPUT]

    def __init__(self, horizon: int, num_agent_ids: int = 0):
        super().__init__()
        self.horizon, self.num_agent_ids = horizon, num_agent_ids

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        observation = td.get(OBSERVATION)
        if self.num_agent_ids:
            observation = torch.cat([observation, agent_ids(observation, self.num_agent_ids)], -1)
        return td.set(POLICY_INPUT, observation)


class WithExploration(TensorDictModuleBase):
    """Runs ``module`` under an exploration type of its own: sampling (``RANDOM``) for the
    behaviour policy, the distribution's mode (``DETERMINISTIC``) for the greedy one,
    whoever calls it (a Collector sets ``RANDOM`` for everything it runs)."""

    def __init__(self, module: TensorDictModuleBase, exploration):
        super().__init__()
        self.module, self.exploration = module, exploration
        self.in_keys, self.out_keys = list(module.in_keys), list(module.out_keys)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        from torchrl.envs.utils import set_exploration_type

        with set_exploration_type(self.exploration):
            return self.module(td)


class MAPPO(ModuleLearner):
    config_class = MAPPOConfig

    def __init__(self, cfg: MAPPOConfig, info: EnvInfo, seed: int):
        super().__init__(cfg, info, seed)
        from torchrl.envs.utils import ExplorationType
        from torchrl.modules import MaskedCategorical, ProbabilisticActor, ValueOperator
        from torchrl.modules.models.multiagent import MultiAgentMLP
        from torchrl.objectives import ClipPPOLoss, ValueEstimators

        torch.manual_seed(seed)  # network initialisation
        self.device = torch.device(cfg.device)
        n, d = info.num_agents, info.max_degree
        ids = n if cfg.agent_id else 0
        observation_size = 3 + d + ids
        layers = dict(depth=cfg.depth, num_cells=cfg.hidden, activation_class=nn.Tanh, device=self.device)

        # Policy: one MLP for every UAV (share_params), its own observation in, D logits out
        actor_net = MultiAgentMLP(observation_size, d, n, centralised=False, share_params=cfg.share_params, **layers)
        self.actor_net = TensorDictSequential(  # the observation, then the logits
            FlatObservation(info.horizon, ids), TensorDictModule(actor_net, in_keys=[POLICY_INPUT], out_keys=[("agents", "logits")]))
        self.actor = ProbabilisticActor(
            self.actor_net, in_keys={"logits": ("agents", "logits"), "mask": ("agents", "action_mask")}, out_keys=[("agents", "action")],
            distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=("agents", "action_log_prob"),
        )
        # Critic: MAPPO's reads every UAV's observation (one team value, expanded to the UAVs), IPPO's its own UAV's
        critic_net = MultiAgentMLP(observation_size, 1, n, centralised=cfg.centralised_critic, share_params=cfg.share_params, **layers)
        self.critic = TensorDictSequential(
            FlatObservation(info.horizon, ids), ValueOperator(critic_net, in_keys=[POLICY_INPUT], out_keys=[("agents", "state_value")]))

        # Loss: clipped PPO; advantages normalised over the batch and slots for each UAV
        self.loss = ClipPPOLoss(
            self.actor, self.critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coef, critic_coeff=cfg.critic_coef,
            loss_critic_type=cfg.loss_critic_type, normalize_advantage=cfg.normalize_advantage, normalize_advantage_exclude_dims=(-2,),
        )
        self.loss.set_keys(
            action=("agents", "action"), sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
            reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"),
            advantage=("agents", "advantage"), value_target=("agents", "value_target"),
        )
        self.loss.make_value_estimator(ValueEstimators.GAE, gamma=cfg.gamma, lmbda=cfg.gae_lambda)
        self.optimiser = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)

        self.explore_policy = WithExploration(self.actor, ExplorationType.RANDOM)
        self.greedy = WithExploration(self.actor, ExplorationType.DETERMINISTIC)

    def as_module(self, explore: bool) -> TensorDictModuleBase:
        return on_device(self.explore_policy if explore else self.greedy, self.device)

    def targets(self, batch: TensorDictBase) -> TensorDictBase:
        """GAE advantages and value targets of B whole episodes ``[B, T]``, in place, on the
        whole batch before minibatching (the loss would compute them on a copy per minibatch).

        The root done is expanded to every UAV (the recipe's ``DoneTransform``), and the horizon
        is terminal: the learner sees the slot, so the state after the last slot has no future."""
        nxt = batch.get("next")
        n = self.info.num_agents
        nxt.set(("agents", "reward"), nxt.get(("agents", "reward")) * self.cfg.reward_scale)
        done = nxt.get("done")
        for key, value in (("done", done), ("terminated", nxt.get("terminated") | done)):
            nxt.set(("agents", key), value.unsqueeze(-2).expand(*value.shape[:-1], n, 1))
        with torch.no_grad():
            self.loss.value_estimator(batch, params=self.loss.critic_network_params, target_params=self.loss.target_critic_network_params)
        return batch

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """PPO on B whole episodes ``[B, T]``: ``algo.epochs`` passes, each in a fresh random
        order of the B x T transitions, ``algo.minibatch_size`` at a time."""
        c = self.cfg
        batch = self.targets(batch.to(self.device))
        flat = batch.select(*self.actor.in_keys, ("agents", "action"), ("agents", "action_log_prob"), ("agents", "advantage"),
                            ("agents", "value_target"), strict=False).reshape(-1)
        logged = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction", "explained_variance")
        stats = dict.fromkeys((*logged, "grad_norm"), 0.0)
        steps = 0
        for _ in range(c.epochs):
            order = torch.randperm(flat.shape[0], generator=self.rng)
            for start in range(0, flat.shape[0], c.minibatch_size):
                out = self.loss(flat[order[start:start + c.minibatch_size]])
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self.optimiser.zero_grad()
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), c.max_grad_norm)
                self.optimiser.step()
                for k in logged:
                    stats[k] += float(out[k].detach().mean())  # (explained variance: per UAV, averaged)
                stats["grad_norm"] += float(grad_norm)
                steps += 1
        return {k: v / steps for k, v in stats.items()}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "loss": self.loss.state_dict(), "optimiser": self.optimiser.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.loss.load_state_dict(state["loss"])
        self.optimiser.load_state_dict(state["optimiser"])
