# Beyond the paper: 10 UAVs and 1000 users over 3 km x 3 km (hotspots), for the scale
# presets (+preset=scale, +preset=scale_inter_cell) and experiments/bench/bench_scale.py
defaults:
  - paper
  - _self_

name: scale
area_m: 3000.0
num_uavs: 10
num_users: 1000
num_hotspots: 8
hotspot_sigma_m: 150.0
