defaults:
  - schema
  - _self_

episodes: 5000        # the paper's 5000 Q-learning episodes
num_envs: 16          # B parallel episodes per update batch
checkpoint_every: 1000
resume: null
progress: true
