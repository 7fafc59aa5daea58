# python -m rl_uav.train +algo=iql        (+algo=static; graph=ra_qagc|kmeans|snr|grid|...)
# python -m rl_uav.train -m +algo=iql,static graph=ra_qagc,kmeans,snr seed=0,1,2
# python -m rl_uav.train +experiment=ra_qagc   (a named scheme of the paper: conf/experiment/)
defaults:
  - scenario: paper
  - channel: default
  - graph: ra_qagc
  - train: default
  - eval: default
  - logger: tensorboard
  - _self_

scheme: null   # set by +experiment=<scheme> (conf/experiment/); results.json carries it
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
