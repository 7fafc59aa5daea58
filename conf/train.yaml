# python -m rl_uav.train +algo=iql        (+algo=static; graph=ra_qagc|kmeans|snr|grid|...)
# python -m rl_uav.train -m +algo=iql,static graph=ra_qagc,kmeans,snr seed=0,1,2
defaults:
  - scenario: paper
  - channel: default
  - graph: ra_qagc
  - train: default
  - eval: default
  - logger: tensorboard
  - _self_

seed: 0   # learning seed (exploration, start waypoints, fading); scenario.seed fixes the users

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [train.resume, train.progress]
