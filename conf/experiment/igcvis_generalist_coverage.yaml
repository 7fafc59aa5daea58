# @package _global_
# the generalist (igcvis_generalist: a fresh user layout every training episode) with the
# coverage link feature of igcvis_coverage; score it zero-shot with eval.scenario_seeds=[...]
# python -m rl_uav.train +experiment=igcvis_generalist_coverage 'eval.scenario_seeds=[0,1,2,3,4]'
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_generalist_coverage
scenario:
  resample: episode
  seed: 1000   # where the tiers sit, and the layout of the run's own evaluation (none of the comparison's)
algo:
  coverage: true
