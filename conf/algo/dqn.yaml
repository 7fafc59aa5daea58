# JUTAP-style centralised DQN over the joint move of all UAVs (double DQN, soft target,
# replay), on the 100 m grid by default (9^3 = 729 joint actions); graph=... overrides it
defaults:
  - dqn_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: dqn
hidden: 256
layers: 2
dueling: true   # V(s) + A(s, a) - mean legal A
lr: 2.5e-4    # swept: 2.5e-4, 5e-4, 1e-3 (docs/findings/deep_learners.md)
gamma: 0.95
n_step: 1                # rewards summed before bootstrapping with gamma^n (swept: 1, 3)
batch_size: 512
buffer_size: 20000
warmup_slots: 10
update_every: 4          # slots between rounds of gradient steps
updates_per_round: 1     # replay ratio: 512 x 1 / (20 x 4) = 6.4 samples per transition, as 128 every slot
tau: 0.04                # per gradient step: the target's time constant stays 25 slots
eps_start: 1.0
eps_end: 0.05
eps_decay_episodes: 2500   # swept: 2500, 5000
reward_scale: 0.01
grad_clip: 10.0
max_joint_actions: 4096
device: cpu
