# @package _global_
# K-means: UAVs held static at the K-means centroids of the users
# python -m rl_uav.train +experiment=kmeans
defaults:
  - /algo: static
  - override /graph: kmeans_static
  - _self_

scheme: kmeans
