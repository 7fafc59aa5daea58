# @package _global_
# Yardstick: a planner that knows the users one slot ahead, from the learners' fixed starts
# python -m rl_uav.train +experiment=tracker scenario=paper_mobile algo.horizon=10
defaults:
  - /algo: tracker
  - _self_

scheme: tracker
