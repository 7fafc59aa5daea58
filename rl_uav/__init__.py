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
