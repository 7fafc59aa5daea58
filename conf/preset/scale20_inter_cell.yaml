# @package _global_
# The N = 20 preset under inter_cell interference, to report beside co_channel
defaults:
  - scale20
  - _self_

channel:
  interference: inter_cell
