# Pedestrians: every user walks at 1.5 m/s to a random destination and picks a new one on arrival
# (random waypoint, no pause); the hotspots of Table 1 dissolve slowly over the 250 s horizon.
defaults:
  - paper
  - _self_

name: walk
mobility: random_waypoint
user_speed_mps: 1.5
