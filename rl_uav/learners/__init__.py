"""Stage-2 learners, by the name ``+algo=<name>`` selects."""

from rl_uav.learners.base import EnvInfo, Learner, RandomLegalPolicy
from rl_uav.learners.dqn import DQN, DQNConfig
from rl_uav.learners.iql import IQL, IQLConfig
from rl_uav.learners.static import Static, StaticConfig

LEARNERS: dict[str, type[Learner]] = {"iql": IQL, "dqn": DQN, "static": Static}

__all__ = ["DQN", "DQNConfig", "IQL", "RandomLegalPolicy", "LEARNERS", "EnvInfo", "IQLConfig", "Learner", "Static", "StaticConfig"]
