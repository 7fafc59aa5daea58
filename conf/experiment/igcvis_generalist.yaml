# @package _global_
# iGCVis trained once for any user layout: every training episode draws a fresh layout from
# the scenario's distribution; score it zero-shot with eval.scenario_seeds=[...]
# python -m rl_uav.train +experiment=igcvis_generalist 'eval.scenario_seeds=[0,1,2,3,4]'
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_generalist
scenario:
  resample: episode
  seed: 1000   # where the tiers sit, and the layout of the run's own evaluation (none of the comparison's)
