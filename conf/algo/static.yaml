# The condenser's deployment, held for the whole episode (positioning baselines)
defaults:
  - static_schema
  - _self_

name: static
