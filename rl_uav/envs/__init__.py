"""Stage 2 environments (TorchRL)."""

from rl_uav.envs.graph_env import GraphEnv, masked

__all__ = ["GraphEnv", "masked"]
