# @package _global_
# MAPPO (TorchRL's multi-agent recipe: shared MultiAgentMLP actor, centralised MultiAgentMLP critic,
# ClipPPOLoss, GAE) on the 100 m grid, no condensation
# python -m rl_uav.train +experiment=mappo
defaults:
  - /algo: mappo
  - _self_

scheme: mappo
