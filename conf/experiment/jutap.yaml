# @package _global_
# JUTAP-style centralised double DQN over the joint move on the 100 m grid, no condensation
# python -m rl_uav.train +experiment=jutap
defaults:
  - /algo: dqn
  - _self_

scheme: jutap
