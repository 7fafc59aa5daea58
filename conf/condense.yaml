# python -m rl_uav.condense graph=ra_qagc   (graph=kmeans|snr|grid|random|kmeans_static|optimal)
defaults:
  - scenario: paper
  - channel: default
  - graph: ra_qagc
  - eval: default
  - _self_

seed: 0   # fading draws of the summary's metrics
