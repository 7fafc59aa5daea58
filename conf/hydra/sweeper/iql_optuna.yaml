# @package hydra.sweeper
# Optuna search over tabular IQL's alpha, gamma and epsilon schedule (hydra-optuna-sweeper,
# extra [optuna]); the objective is the run's time-averaged total throughput (the train
# app returns it), maximised:
#   python -m rl_uav.train -m hydra/sweeper=iql_optuna +experiment=ra_qagc scenario.seed=100 \
#     'hydra.sweep.subdir=${hydra.job.num}'
# Tune on scenario seeds you do not report (here 100), or the search fits the test set.
# The sampler is seeded; each trial is one training run at the full budget (about half a
# minute); the subdir override keeps trial folders short (the trial's values are long floats).
defaults:
  - optuna

direction: maximize
study_name: iql_ra_qagc
n_trials: 40
n_jobs: 1
sampler:
  seed: 0
params:
  algo.alpha: interval(0.05, 0.5)
  algo.gamma: interval(0.5, 0.99)
  algo.eps_decay_episodes: range(1000, 5000, step=500)
  algo.eps_end: interval(0.01, 0.2)
