# VDN: one Q per UAV over its own D moves, summed into the team's (factorised: N x D
# outputs, not D^N), TD(0) with a soft target, replay; on the 100 m grid by
# default, and on any graph (graph=ra_qagc), where the joint DQN refuses
defaults:
  - vdn_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: vdn
hidden: 128
layers: 2
lr: 1.0e-3                # tuned: 1e-3 over 5e-4 on the held-out scenarios (docs/findings/deep_learners.md)
gamma: 0.95
n_step: 1                # rewards summed before bootstrapping with gamma^n (swept: 1, 3)
batch_size: 256
buffer_size: 20000
warmup_slots: 10
update_every: 2          # slots between rounds of gradient steps
updates_per_round: 1     # replay ratio: 256 x 1 / (20 x 2) = 6.4 samples per transition
tau: 0.02                # per gradient step
eps_start: 1.0
eps_end: 0.05
eps_decay_episodes: 2500
reward_scale: 0.01
grad_clip: 10.0
mixer: vdn               # vdn: the sum of the UAVs' values; qmix: QMIX's monotonic mixing of the global state
mixing_embed_dim: 32     # QMIX's mixing layer width
agent_id: false          # each UAV also sees a one-hot of its index (MAPPO's agent id): co-located UAVs can part
gain_features: true      # false: nothing of the gain table in the inputs (the feature-worth study, docs/findings/cities.md)
device: cpu
