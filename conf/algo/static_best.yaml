# Yardstick: the one deployment with the best time-averaged mean-channel utility over the cycle
# (exhaustive within the limit), flown to from the fixed starts and held
defaults:
  - static_best_schema
  - _self_

name: static_best
start: fixed        # deployment: held from slot 0 (as the static schemes are)
exhaustive_limit: ${graph.exhaustive_limit}
