# @package _global_
# N = 10 UAVs, K = 1000 users on 3 km x 3 km, M = 500 waypoints, co_channel interference
# (with this many users, inter_cell lets every other-cell user interfere at full power):
#   python -m rl_uav.train +preset=scale +experiment=ra_qagc
#   python -m rl_uav.train +preset=scale_inter_cell +experiment=ra_qagc   (the same, inter_cell)
defaults:
  - override /scenario: scale
  - _self_

channel:
  interference: co_channel
graph:
  n0: 4000
  n_cand: 1000
  m: 500
  compute_optimum: false   # C(1000, 10) deployments: no exhaustive search
