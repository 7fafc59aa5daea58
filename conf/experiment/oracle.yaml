# @package _global_
# Yardstick: the best deployment of every slot, no hop limit (an upper bound)
# python -m rl_uav.train +experiment=oracle scenario=paper_mobile
defaults:
  - /algo: oracle
  - _self_

scheme: oracle
