# @package _global_
# iGCVis (GVis&Comm-style): GNN actor-critic (PPO) on the 100 m grid, no condensation
# python -m rl_uav.train +experiment=igcvis
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis
