# @package _global_
# GC-km: tabular IQL on the K-means-condensed graph
# python -m rl_uav.train +experiment=gc_kmeans
defaults:
  - /algo: iql
  - override /graph: kmeans
  - _self_

scheme: gc_kmeans
