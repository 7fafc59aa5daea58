# python -m rl_uav.evaluate 'positions=[[250,250],[750,250],[500,750]]'
defaults:
  - scenario: paper
  - channel: default
  - eval: default
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled
  - _self_

positions: [[250, 250], [750, 250], [500, 750]]
seed: 0   # seed of the fading draws

hydra:
  output_subdir: null
  run:
    dir: .
