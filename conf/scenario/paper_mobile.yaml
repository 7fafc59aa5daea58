# The paper's Fig. 6 "moving users over one complete mobility cycle": Table 1's users, whose three
# hotspot centres each run a 150 m circle once per horizon (50 slots x 5 s); users outside hotspots stay.
#   python -m rl_uav.train +experiment=tracker scenario=paper_mobile
defaults:
  - paper
  - _self_

name: paper_mobile
mobility: hotspot_cycle
cycle_radius_m: 150.0
