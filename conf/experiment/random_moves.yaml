# @package _global_
# The benchmark's zero (score 0): uniformly random legal moves every slot from the fixed starts,
# seeded by the run. Not the paper's `random` scheme (random positions, held).
# python -m rl_uav.train +experiment=random_moves
defaults:
  - /algo: random_moves
  - _self_

scheme: random_moves
