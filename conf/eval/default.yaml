defaults:
  - schema
  - _self_

fading_draws: 32   # greedy rollouts, one fading draw each
starts: 8          # distinct start deployments the rollouts cycle through
start_seed: 2024
scenario_seeds: []  # zero-shot: also score the trained policy on these scenario seeds' users (results.json "zero_shot")
policy: greedy      # greedy | behaviour: the policy the learner trained with, as training left it (sampled; seeded by the run)
