# @package _global_
# VDN (factorised value learner) on the 100 m grid, no condensation, beside JUTAP's joint DQN
# python -m rl_uav.train +experiment=vdn        (graph=ra_qagc: on the condensed graph)
defaults:
  - /algo: vdn
  - _self_

scheme: vdn
