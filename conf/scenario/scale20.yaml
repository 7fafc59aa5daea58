# Beyond the paper: 20 UAVs and 2000 users over 4 km x 4 km (hotspots): the scale preset's
# user density (about 120 per km^2) with twice the fleet (+preset=scale20)
defaults:
  - scale
  - _self_

name: scale20
area_m: 4000.0
num_uavs: 20
num_users: 2000
num_hotspots: 16
