"""Typed config schemas, registered with Hydra's ConfigStore.

Each group's YAML files in ``conf/`` start from the schema stored here
(``defaults: [schema, _self_]``), so a typo'd key or a wrong type fails at
composition and the values are validated by the dataclass's ``validate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hydra.core.config_store import ConfigStore

from rl_uav.condensation import GraphConfig
from rl_uav.errors import check_choice, check_finite_fields, check_range
from rl_uav.physics import ChannelConfig, ScenarioConfig


@dataclass
class EvalConfig:
    """Greedy evaluation: rollouts from fixed start deployments, averaged over fading draws."""

    fading_draws: int = 32  # greedy rollouts (one fading draw each)
    # distinct start deployments, drawn from start_seed and shared by every scheme; the
    # rollouts cycle through them. One start scores a deep policy on a single sample of
    # its behaviour, which can be far from typical (a greedy DQN that is good from most
    # starts can stall from one), so the default averages over 8.
    starts: int = 8
    start_seed: int = 2024
    # zero-shot: the trained policy is also scored on the users of these scenario seeds (same
    # config, same graph), into results.json's "zero_shot"; e.g. after scenario.resample=episode
    scenario_seeds: list[int] = field(default_factory=list)
    # which policy is scored: "greedy" (the learner's best move, the comparison's default) or
    # "behaviour", the policy it trained with as training left it (PPO samples its
    # categorical, the epsilon-greedy learners explore at their final epsilon). A greedy
    # policy of homogeneous agents can send them all to one place; the behaviour policy
    # shows what the learner's own training scores saw. Its draws are seeded by the run's seed
    policy: str = "greedy"

    def validate(self, prefix: str = "eval") -> EvalConfig:
        check_finite_fields(self, prefix)
        check_choice(f"{prefix}.policy", self.policy, ["greedy", "behaviour"])
        check_range(f"{prefix}.fading_draws", self.fading_draws, 1, 100_000)
        check_range(f"{prefix}.starts", self.starts, 1, 100_000)
        check_range(f"{prefix}.start_seed", self.start_seed, 0, 2**63 - 1)
        for i, s in enumerate(self.scenario_seeds):
            check_range(f"{prefix}.scenario_seeds[{i}]", s, 0, 2**63 - 1)
        return self


@dataclass
class TrainConfig:
    """The training budget and its bookkeeping (algorithm-independent)."""

    episodes: int = 5000  # rounded up to a multiple of num_envs
    num_envs: int = 20  # parallel episodes per batch (B); 5000 episodes = 250 batches
    checkpoint_every: int = 1000  # episodes
    # a checkpoint file, a run dir holding checkpoints/last.pt, or auto: this run dir's own
    # checkpoint if any, and a finished job (its results.json) is skipped
    resume: str | None = None
    progress: bool = True  # tqdm bar

    def validate(self, prefix: str = "train") -> TrainConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.episodes", self.episodes, 0, 10**9)
        check_range(f"{prefix}.num_envs", self.num_envs, 1, 1_000_000)
        check_range(f"{prefix}.checkpoint_every", self.checkpoint_every, 1, 10**9)
        return self


@dataclass
class LoggerConfig:
    backend: str = "tensorboard"
    exp_name: str = "tb"  # events go to <run dir>/<exp_name>
    figures: bool = True

    def validate(self, prefix: str = "logger") -> LoggerConfig:
        check_finite_fields(self, prefix)
        check_choice(f"{prefix}.backend", self.backend, ["tensorboard"])
        return self


SCHEMAS: dict[str, type] = {
    "scenario": ScenarioConfig,
    "channel": ChannelConfig,
    "eval": EvalConfig,
    "graph": GraphConfig,
    "train": TrainConfig,
    "logger": LoggerConfig,
}


def register() -> None:
    """Store every group schema as ``<group>/schema``, each algorithm's (learner or planner) as
``algo/<name>_schema``, and each installed plugin's defaults as ``algo/<name>``."""
    from rl_uav.learners import LEARNERS
    from rl_uav.planners import PLANNERS

    cs = ConfigStore.instance()
    for group, node in SCHEMAS.items():
        cs.store(group=group, name="schema", node=node)
    for name, learner in {**LEARNERS, **PLANNERS}.items():
        cs.store(group="algo", name=f"{name}_schema", node=learner.config_class)
    from rl_uav.learners.registry import store_plugin_configs

    store_plugin_configs(cs)  # installed packages' learners and planners (entry points)
    from rl_uav.experiment.launchers import expose_launcher_plugin

    expose_launcher_plugin()
