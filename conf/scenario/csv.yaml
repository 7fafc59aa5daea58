# Users from a CSV of x,y,priority rows (metres; priority 0/1), the paper's channel and fleet.
#   python -m rl_uav.train +algo=iql scenario=csv scenario.users_csv=examples/users.csv
# The file fixes the users: their number and priority tier come from it.
defaults:
  - paper
  - _self_

name: csv
layout: csv
users_csv: null   # required: the path of your CSV
num_users: null
priority_ratio: null
