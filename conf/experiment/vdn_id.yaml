# @package _global_
# VDN whose shared Q network also reads each UAV's index (one-hot, MAPPO's agent id), so two
# UAVs on one waypoint need not take the same greedy move
# python -m rl_uav.train +experiment=vdn_id
defaults:
  - /algo: vdn
  - _self_

scheme: vdn_id
algo:
  agent_id: true
