# @package _global_
# the taught generalist (igcvis_generalist_teacher) whose action is the fleet's deployment, picked
# waypoint by waypoint from the users (algo.action=deployment), assigned to the UAVs by fewest hops
# and flown there; the teacher's label is static_best's deployment of the episode's users, also in
# teacher-forced passes (algo.teacher_epochs) on layouts replayed from all training so far (algo.teacher_replay),
# all budget long; the critic reads the map (algo.global_view)
# python -m rl_uav.train +experiment=igcvis_generalist_deployment 'eval.scenario_seeds=[0,1,2,3,4]'
defaults:
  - /algo: gnn_ac
  - _self_

scheme: igcvis_generalist_deployment
scenario:
  resample: episode
  seed: 1000   # where the tiers sit, and the layout of the run's own evaluation (none of the comparison's)
algo:
  coverage: true
  global_view: true
  teacher: static_best
  action: deployment
  teacher_epochs: 8   # teacher-forced passes per batch while the teacher weighs (cheap: the actor reads only the users)
  teacher_episodes: 5000   # the teacher weighs all budget long, falling to 0 at its end (chosen held out: README)
  teacher_replay: 5000   # the teacher-forced passes draw 64 layouts at a time from every labelled layout of training (chosen held out: README)
