defaults:
  - schema
  - _self_

episodes: 5000        # the paper's 5000 Q-learning episodes
num_envs: 20          # B parallel episodes per update batch (5000 = 250 batches)
checkpoint_every: 1000
resume: null
progress: true
