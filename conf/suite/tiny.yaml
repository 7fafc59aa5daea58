# A test suite: two tiny tasks (30 users, 10 slots) that run in seconds (tests/test_benchmark.py)
version: tiny
defaults_for_tasks: &task
  graphs: [grid_coarse, ra_qagc, random]
  reference_graph: grid_coarse
  scenario_seeds: [0, 1]
  learning_seeds: [0, 1]
  tuning_scenario_seeds: [100]
  budget_env_steps: 400
  yardsticks: {tracker: {horizon: 2, max_rounds: 2, init: static_best}}
  smoke: {budget_env_steps: 200, overrides: [], yardsticks: {tracker: {horizon: 1}}}
tasks:
  still:
    <<: *task
    overrides: [scenario=paper, scenario.num_users=30, scenario.horizon=10, eval.fading_draws=2, eval.starts=2, logger.figures=false]
  moving:
    <<: *task
    overrides: [scenario=paper_mobile, scenario.num_users=30, scenario.horizon=10, eval.fading_draws=2, eval.starts=2, logger.figures=false]
