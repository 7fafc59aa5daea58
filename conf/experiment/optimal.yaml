# @package _global_
# Optimal: the exhaustive best static deployment over the N_cand pre-screened candidates (an upper reference)
# python -m rl_uav.train +experiment=optimal
defaults:
  - /algo: static
  - override /graph: optimal
  - _self_

scheme: optimal
