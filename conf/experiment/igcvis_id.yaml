# @package _global_
# iGCVis whose shared actor also reads each UAV's index (one-hot, MAPPO's agent id), so two
# UAVs on one waypoint need not take the same greedy move
# python -m rl_uav.train +experiment=igcvis_id
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_id
algo:
  agent_id: true
