# @package _global_
# QMIX (factorised value learner with a monotonic mixing network of the global state) on
# the 100 m grid, beside VDN's sum and JUTAP's joint DQN
# python -m rl_uav.train +experiment=qmix        (graph=ra_qagc: on the condensed graph)
defaults:
  - /algo: vdn
  - _self_

scheme: qmix
algo:
  mixer: qmix
