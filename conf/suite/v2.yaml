# rl_uav benchmark suite v2: python -m rl_uav.benchmark +experiment=NAME suite=v2 budget=full|smoke
# v2 = v1's seven tasks, unchanged (their hashes, so their v1 records are reused), and two cities
# the planners do not know: city and city_mobile.
# Every task fixes: its Hydra overrides of conf/train.yaml (scenario preset, channel, slots), the
# graphs a scheme may use, the reference graph of its normalisers (random_moves = 0, static_best = 1),
# the reported seeds (scenario seeds x learning seeds), tuning seeds (never reported), the training
# budget in env steps (one env step = one slot of one episode; the same for every learner), the
# yardsticks' settings and the smoke settings. A task's hash covers all of it but the seeds:
# change a setting and the task gets a new hash (its old records are not pooled with new ones).
version: v2
defaults_for_tasks: &task
  graphs: [ra_qagc, kmeans, kmeans_static, snr, random, optimal, grid_coarse]
  # the planners' graph (M = 100 waypoints, static_best exhaustive over C(102, 3) = 171,700
  # deployments); the finest graph the built-in schemes use here with an exhaustive normaliser
  reference_graph: ra_qagc
  scenario_seeds: [0, 1, 2, 3, 4]
  learning_seeds: [0, 1, 2]
  tuning_scenario_seeds: [100, 101, 102]
  budget_env_steps: 250000   # 5000 episodes x 50 slots: the paper's Q-learning budget
  yardsticks: {tracker: {horizon: 10, max_rounds: 10, init: static_best}}
  # smoke: the planners at their cheapest (static_best by greedy additions and swaps, recorded as
  # search: greedy_swap; the tracker one slot ahead): a plugin author's first run, not comparable
  smoke: {budget_env_steps: 1000, overrides: [eval.fading_draws=4, eval.starts=2], yardsticks: {tracker: {horizon: 1}, static_best: {exhaustive_limit: 1}}}
tasks:
  paper:          # the paper's Table 1 scenario, static users
    <<: *task
    overrides: [scenario=paper]
  paper_mobile:   # Table 1's hotspots circling once per episode (the paper's Fig. 6)
    <<: *task
    overrides: [scenario=paper_mobile]
    # a 10-slot horizon cost 6-8 min a run here on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
  migration:      # crowds walking between venues and back (30 s slots)
    <<: *task
    overrides: [scenario=migration]
    # a 10-slot horizon cost 6-8 min a run here on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
  walk:           # pedestrians, random waypoint at 1.5 m/s
    <<: *task
    overrides: [scenario=walk]
    # a 10-slot horizon cost 6-8 min a run here on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
  vehicle:        # vehicles, random waypoint at 10 m/s
    <<: *task
    overrides: [scenario=vehicle]
    # a 10-slot horizon cost 6-8 min a run here on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
  trace:          # the shipped trace (examples/trace.csv: 40 users over 50 slots)
    <<: *task
    overrides: [scenario=trace, scenario.users_csv=examples/trace.csv]
    # a 10-slot horizon cost 6-8 min a run here on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
    # the file fixes the users, so a scenario seed changes nothing: one scenario, 15 learning seeds
    scenario_seeds: [0]
    learning_seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
    tuning_scenario_seeds: []
  scale10:        # 10 UAVs, 1000 users on 3 km x 3 km (the scale preset)
    <<: *task
    overrides: [+preset=scale]
    graphs: [ra_qagc, kmeans, kmeans_static, snr, random, grid_coarse]
    # M = 500, N = 10: no exhaustive search; static_best and the tracker's init use greedy
    # additions and swaps (recorded as search: greedy_swap in each run's results.json)
    budget_env_steps: 25000  # 500 episodes: what is affordable at this size today
    yardsticks: {tracker: {horizon: 1, max_rounds: 3, init: static_best}}
    smoke: {budget_env_steps: 500, overrides: [eval.fading_draws=2, eval.starts=1], yardsticks: {tracker: {horizon: 1}, static_best: {exhaustive_limit: 1}}}
  city:           # Table 1's static users over an explicit urban city (ITU-R P.1410, one per scenario seed)
    <<: *task
    overrides: [scenario=paper, channel=city]
    # every planner plans with the textbook sigmoid (what a practitioner without a city map has)
    # unless it is given the city (map_yardsticks: rows <name>+city_map, the upper references);
    # the reference graph is the channel-blind 100 m grid, which no textbook condensation chose
    # (10 x 10 cells: static_best exhaustive over C(102, 3) = 171,700 deployments)
    reference_graph: grid_coarse
    unit: static_best+city_map   # the score's 1: the best held deployment planned on the true city
    map_yardsticks: [static_best, static_best_hold, oracle, tracker, tracker_hold, tracker_velocity]
  city_mobile:    # the migration preset (crowds walking between venues) over an explicit urban city
    <<: *task
    overrides: [scenario=migration, channel=city]
    reference_graph: grid_coarse
    unit: static_best+city_map
    map_yardsticks: [static_best, static_best_hold, oracle, tracker, tracker_hold, tracker_velocity]
    # a 10-slot horizon cost 6-8 min a run on moving users (under load): 3 slots, 3 rounds
    yardsticks: {tracker: {horizon: 3, max_rounds: 3, init: static_best}}
