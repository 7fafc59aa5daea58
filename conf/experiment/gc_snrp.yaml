# @package _global_
# GC-SNRP: tabular IQL on the SNR-nominated graph (equal votes)
# python -m rl_uav.train +experiment=gc_snrp
defaults:
  - /algo: iql
  - override /graph: snr
  - _self_

scheme: gc_snrp
