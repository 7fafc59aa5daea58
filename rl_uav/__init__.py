"""rl_uav: trajectory learning for multi-UAV aerial base stations.

Layers, bottom up (each imports only the ones below it):
    physics       channel, scenarios, metrics (pure torch, no RL)
    condensation  continuous area -> small waypoint graph (stage 1)
    envs          TorchRL environment over a waypoint graph (stage 2)
    learners      IQL, static deployments, (later) DQN and GNN actor-critic
    experiment    Hydra apps: evaluate, condense, train
    reporting     figures and tables made from saved results
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    """``rl_uav.make_env`` imported when first used: ``import rl_uav`` stays light (no torch)."""
    if name == "make_env":
        from rl_uav.integrations.factory import make_env

        return make_env
    raise AttributeError(f"module 'rl_uav' has no attribute {name!r}")


__all__ = ["make_env"]
