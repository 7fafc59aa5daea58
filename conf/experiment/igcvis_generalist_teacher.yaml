# @package _global_
# the coverage generalist (igcvis_generalist_coverage) kickstarted from the static_best planner:
# in every state of its own training episodes a transform labels the planner's move (the
# flight to the best static deployment of that episode's users), and the loss adds the policy's
# cross-entropy to it, falling to 0 by episode 2500; scored zero-shot, with no teacher, as ever
# python -m rl_uav.train +experiment=igcvis_generalist_teacher 'eval.scenario_seeds=[0,1,2,3,4]'
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_generalist_teacher
scenario:
  resample: episode
  seed: 1000   # where the tiers sit, and the layout of the run's own evaluation (none of the comparison's)
algo:
  coverage: true
  teacher: static_best
