# @package _global_
# RA-QAGC (the paper's method): rate-aware condensation by annealing, then tabular IQL
# python -m rl_uav.train +experiment=ra_qagc
defaults:
  - /algo: iql
  - override /graph: ra_qagc
  - _self_

scheme: ra_qagc
