"""Stage-2 learners, by the name ``+algo=<name>`` selects."""

from rl_uav.learners.base import EnvInfo, Learner, RandomLegalPolicy
from rl_uav.learners.iql import IQL, IQLConfig
from rl_uav.learners.static import Static, StaticConfig

LEARNERS: dict[str, type[Learner]] = {"iql": IQL, "static": Static}

__all__ = ["IQL", "RandomLegalPolicy", "LEARNERS", "EnvInfo", "IQLConfig", "Learner", "Static", "StaticConfig"]
