# @package _global_
# Ablation: the RA-QAGC deployment held static (no IQL)
# python -m rl_uav.train +experiment=static_ra_qagc
defaults:
  - /algo: static
  - override /graph: ra_qagc
  - _self_

scheme: static_ra_qagc
