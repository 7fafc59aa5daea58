# @package _global_
# Ablation: the GVis&Comm-style GNN actor-critic on the RA-QAGC graph (condensation + deep RL)
# python -m rl_uav.train +experiment=igcvis_ra_qagc
defaults:
  - /algo: gnn_ac
  - override /graph: ra_qagc
  - _self_

scheme: igcvis_ra_qagc
