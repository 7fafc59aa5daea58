# The same learner reached by _target_ instead of the entry point (no installation needed,
# only an importable rl_uav_bandit):
#   python -m rl_uav.train hydra.searchpath=[pkg://rl_uav_bandit.conf] +algo=bandit_target
# The keys below, less _target_, are checked against EpsilonGreedyBandit.config_class.
_target_: rl_uav_bandit.EpsilonGreedyBandit
name: bandit
eps_start: 1.0
eps_end: 0.05
eps_decay_episodes: 2000
