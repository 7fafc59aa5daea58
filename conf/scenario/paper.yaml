# Paper Table 1 (RA-QAGC): 1 km^2, 3 UAVs at 100 m, 100 users, 30 % priority,
# high-density hotspots. v_max, dt and T are not in the paper: our defaults (docs/concepts/model.md: Interpretations).
defaults:
  - schema
  - _self_

name: paper
area_m: 1000.0
num_uavs: 3
altitude_m: 100.0
num_users: 100
priority_ratio: 0.3
layout: hotspots
num_hotspots: 3
hotspot_fraction: 0.7
hotspot_sigma_m: 80.0
mobility: static
v_max_mps: 30.0
slot_s: 5.0
horizon: 50
seed: 0
resample: none     # episode: every training episode draws a fresh layout from this distribution (evaluation: seed's users)
