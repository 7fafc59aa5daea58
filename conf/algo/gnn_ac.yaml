# GVis&Comm-style GNN actor-critic (PPO), on the 100 m grid by default; the actor scores
# each legal next waypoint from its own features, so it also runs on condensed graphs.
# Its options and their defaults are the dataclass's (rl_uav/learners/gnn_ac.py, the generalist's
# in rl_uav/learners/generalist.py), tuned on the held-out scenario seeds 100-102
# (docs: the deep learners); an experiment sets only what differs.
defaults:
  - gnn_ac_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: gnn_ac
