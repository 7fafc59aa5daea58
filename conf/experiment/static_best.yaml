# @package _global_
# Yardstick: the best single deployment for the whole cycle (mean channel), flown to from the fixed starts
# python -m rl_uav.train +experiment=static_best scenario=paper_mobile
defaults:
  - /algo: static_best
  - _self_

scheme: static_best
