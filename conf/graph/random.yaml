# Static random deployment: N uniform positions, redrawn from the learning seed, so a
# seed sweep (seed=0,1,2,...) averages over draws instead of repeating one
defaults:
  - schema
  - _self_

name: random
seed: ${seed}
