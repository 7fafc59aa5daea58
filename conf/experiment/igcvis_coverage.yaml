# @package _global_
# iGCVis whose links to the users also carry how far a waypoint's gain is above the best other
# UAV's (which users a move takes over from the others): off in igcvis, see the README
# python -m rl_uav.train +experiment=igcvis_coverage
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_coverage
algo:
  coverage: true
