# @package _global_
# Random: N uniform positions (redrawn from the learning seed), held static
# python -m rl_uav.train +experiment=random
defaults:
  - /algo: static
  - override /graph: random
  - _self_

scheme: random
