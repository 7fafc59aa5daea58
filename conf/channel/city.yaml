# The paper's channel over an explicit city (ITU-R P.1410 urban, one per scenario seed):
# a link is LoS when it clears every building. Planners and condensers still use the sigmoid
# unless told otherwise (algo.channel_model=city, channel.city.condensers=city).
# python -m rl_uav.train +experiment=static_best channel=city
defaults:
  - default
  - _self_

los_model: city
