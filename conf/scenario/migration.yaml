# Crowds that migrate between venues (a match day): each of Table 1's three hotspot crowds dwells at
# its venue, walks at 1.4 m/s to a second venue venue_distance_m away (a stadium, a transit hub), dwells,
# and walks back, once per cycle of 50 slots x 30 s (25 min). UAVs cruise at 5 m/s: one hop is still
# 150 m. Users outside hotspots stay put. The distance was chosen from the yardsticks' table of experiments/studies/mobility_table.py.
defaults:
  - paper
  - _self_

name: migration
mobility: migration
venue_distance_m: 500.0
user_speed_mps: 1.4
slot_s: 30.0
v_max_mps: 5.0
