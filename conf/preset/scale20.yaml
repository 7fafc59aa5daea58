# @package _global_
# N = 20 UAVs, K = 2000 users on 4 km x 4 km, M = 1000 waypoints, co_channel interference:
#   python -m rl_uav.train +preset=scale20 +experiment=ra_qagc
#   python -m rl_uav.train +preset=scale20_inter_cell +experiment=ra_qagc   (the same, inter_cell)
defaults:
  - override /scenario: scale20
  - _self_

channel:
  interference: co_channel
graph:
  n0: 8000
  n_cand: 2000
  m: 1000
  # 8 chains, not 32: at N = 20 more steps per chain pay more than more chains (measured, scenario
  # seeds 0 and 1: J -1951 and -1839 against -1889 and -1753 with 32 chains, at a quarter of the cost)
  chains: 8
  compute_optimum: false   # C(2000, 20) deployments: no exhaustive search
