defaults:
  - schema
  - _self_

fading_draws: 32
start_seed: 2024
