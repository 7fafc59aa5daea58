# @package _global_
# Yardstick: the best single deployment for the whole cycle, held from slot 0 (no flight)
# python -m rl_uav.train +experiment=static_best_hold
defaults:
  - /algo: static_best
  - _self_

algo:
  start: deployment
scheme: static_best_hold
