defaults:
  - schema
  - _self_

backend: tensorboard
exp_name: tb
figures: true
