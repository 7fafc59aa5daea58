# @package _global_
# the kickstarted generalist (igcvis_generalist_teacher) with the map of the whole layout
# (algo.global_view) and two self-attention layers over the map's waypoints (algo.map_layers),
# so a waypoint's embedding compares it with the rest of the map; scored zero-shot, as ever
# python -m rl_uav.train +experiment=igcvis_generalist_map 'eval.scenario_seeds=[0,1,2,3,4]'
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_generalist_map
scenario:
  resample: episode
  seed: 1000   # where the tiers sit, and the layout of the run's own evaluation (none of the comparison's)
algo:
  coverage: true
  teacher: static_best
  global_view: true
  map_layers: 2
