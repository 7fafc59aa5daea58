"""Stage-2 learners, by the name ``+algo=<name>`` selects."""

from rl_uav.learners.base import EnvInfo, Learner, RandomLegalPolicy
from rl_uav.learners.dqn import DQN, DQNConfig
from rl_uav.learners.generalist import GeneralistConfig, GeneralistGNNAC
from rl_uav.learners.gnn_ac import GNNAC, GNNACConfig
from rl_uav.learners.iql import IQL, IQLConfig
from rl_uav.learners.mappo import MAPPO, MAPPOConfig
from rl_uav.learners.static import Static, StaticConfig
from rl_uav.learners.vdn import VDN, VDNConfig

# gnn_ac: the per-layout baseline (GNNAC) with the generalist's options, off by default
LEARNERS: dict[str, type[Learner]] = {"iql": IQL, "dqn": DQN, "gnn_ac": GeneralistGNNAC, "static": Static, "vdn": VDN, "mappo": MAPPO}

__all__ = ["DQN", "DQNConfig", "GNNAC", "GNNACConfig", "GeneralistConfig", "GeneralistGNNAC", "IQL", "RandomLegalPolicy", "LEARNERS", "EnvInfo", "IQLConfig", "Learner", "Static", "StaticConfig", "VDN", "VDNConfig"]
