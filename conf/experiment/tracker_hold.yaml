# @package _global_
# Yardstick: the causal tracker, forecasting that the users stay where they were last seen
# python -m rl_uav.train +experiment=tracker_hold scenario=paper_mobile
defaults:
  - /algo: tracker
  - _self_

algo:
  forecast: hold
scheme: tracker_hold
