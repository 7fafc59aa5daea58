"""Hydra configs, shipped in the wheel as ``rl_uav.conf`` (found through ``pkg://rl_uav.conf``)."""
