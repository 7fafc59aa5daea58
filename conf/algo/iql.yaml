# Tabular IQL (paper Eq. 9): alpha 0.25, gamma 0.95, epsilon-greedy decaying over 5000 episodes
defaults:
  - iql_schema
  - _self_

name: iql
alpha: 0.25
gamma: 0.95
eps_start: 1.0
eps_end: 0.05
eps_decay_episodes: 5000
state: waypoint   # waypoint_time adds the slot index (moving users)
