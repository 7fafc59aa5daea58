# Vehicles: every user drives at 10 m/s (36 km/h) to a random destination and on (random waypoint);
# the hotspots of Table 1 dissolve within the horizon.
defaults:
  - paper
  - _self_

name: vehicle
mobility: random_waypoint
user_speed_mps: 10.0
