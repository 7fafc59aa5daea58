"""rl_uav's Hydra launcher ``hydra/launcher=batched`` (found by Hydra in the ``hydra_plugins`` namespace)."""
