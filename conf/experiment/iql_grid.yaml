# @package _global_
# Ablation: tabular IQL on the 100 m grid (the deep learners' action space), no condensation
# python -m rl_uav.train +experiment=iql_grid
defaults:
  - /algo: iql
  - override /graph: grid_coarse
  - _self_

scheme: iql_grid
