# The benchmark's zero: uniformly random legal moves every slot, seeded by the run (no training)
defaults:
  - random_moves_schema
  - _self_

name: random_moves
