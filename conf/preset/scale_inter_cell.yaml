# @package _global_
# The scale preset under inter_cell interference, to report beside co_channel
defaults:
  - scale
  - _self_

channel:
  interference: inter_cell
