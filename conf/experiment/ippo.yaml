# @package _global_
# IPPO (TorchRL's multi-agent recipe with each UAV's critic reading its own observation only)
# on the 100 m grid, no condensation
# python -m rl_uav.train +experiment=ippo
defaults:
  - /algo: mappo
  - _self_

scheme: ippo
algo:
  centralised_critic: false
