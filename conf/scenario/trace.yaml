# Users from a trace: a CSV time series of x,y,priority,slot rows (metres, 0/1, slots 0..horizon-1),
# one row per user and slot (optional column user: an id; else the k-th row of a slot is user k).
#   python -m rl_uav.train +experiment=tracker scenario=trace scenario.users_csv=examples/trace.csv
defaults:
  - paper
  - _self_

name: trace
layout: csv
mobility: trace
users_csv: null   # required: the path of your trace
num_users: null
priority_ratio: null
