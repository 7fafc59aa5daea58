# GVis&Comm-style GNN actor-critic (PPO), on the 100 m grid by default; the actor scores
# each legal next waypoint from its own features, so it also runs on condensed graphs
defaults:
  - gnn_ac_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: gnn_ac
hidden: 64
lr: 1.0e-3   # swept
gamma: 0.95
gae_lambda: 0.95
clip_epsilon: 0.2
entropy_coef: 0.001   # swept: 0.001, 0.01 (and lr 3e-4, 1e-3; README)
critic_coef: 0.5
epochs: 4
minibatch_size: 500
reward_scale: 0.01
grad_clip: 1.0
device: cpu
