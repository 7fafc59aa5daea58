# Yardstick: a model-based planner that knows the users `horizon` slots ahead (receding horizon)
defaults:
  - tracker_schema
  - _self_

name: tracker
horizon: 10         # slots planned ahead (the best of 1, 10, 50 measured: experiments/studies/mobility_table.py); 1 = the best joint legal move for the next slot
joint_limit: 20000  # horizon 1: exhaustive over the D^N joint moves up to this many, else coordinate ascent
max_rounds: 10
init: static_best   # start each search from the flight to static_best (hover: from staying put)
forecast: clairvoyant  # the users' future: clairvoyant (true positions) | hold | velocity (causal: only slots seen so far)
exhaustive_limit: ${graph.exhaustive_limit}
