# @package _global_
# VDN with nothing of the gain table in its inputs: positions, the slot and the moves only, no
# mean-channel gain to any user. The feature-worth study beside `vdn` (docs/findings/cities.md):
# the gain feature is the textbook model's, exact without a city and wrong in one
# python -m rl_uav.train +experiment=vdn_blind
defaults:
  - /algo: vdn
  - _self_

scheme: vdn_blind
algo:
  gain_features: false
