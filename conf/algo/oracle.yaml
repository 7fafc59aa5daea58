# Yardstick: the best deployment of every slot, ignoring the hop limit (an upper bound)
defaults:
  - oracle_schema
  - _self_

name: oracle
exhaustive_limit: ${graph.exhaustive_limit}
