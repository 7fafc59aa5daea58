# @package _global_
# Yardstick: the causal tracker, forecasting each user at the constant velocity of its last two slots
# python -m rl_uav.train +experiment=tracker_velocity scenario=paper_mobile
defaults:
  - /algo: tracker
  - _self_

algo:
  forecast: velocity
scheme: tracker_velocity
