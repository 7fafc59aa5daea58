# MAPPO / IPPO as TorchRL's multi-agent recipe writes them (sota-implementations/multiagent/mappo_ippo.py):
# MultiAgentMLP actor (shared) over each UAV's flat observation [x, y, slot / horizon, action mask],
# a masked categorical over the legal moves, a MultiAgentMLP critic, ClipPPOLoss, GAE.
# centralised_critic: true is MAPPO (+experiment=mappo), false IPPO (+experiment=ippo).
# On the 100 m grid by default; tuned on the held-out scenario seeds (docs/learners/mappo.md)
defaults:
  - mappo_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: mappo
centralised_critic: true     # the critic reads every UAV's observation (MAPPO); false: its own UAV's only (IPPO)
share_params: true           # one actor and one critic for all UAVs (the recipe's shared_parameters)
agent_id: true               # the networks also read a one-hot of the UAV's index: a shared actor otherwise stacks the UAVs (swept)
hidden: 256                  # the recipe's num_cells
depth: 2
lr: 1.0e-3                   # swept with entropy_coef on the held-out scenario: experiments/results/sweep_mappo
gamma: 0.95
gae_lambda: 0.95
clip_epsilon: 0.2
entropy_coef: 0.01           # swept
critic_coef: 1.0
loss_critic_type: smooth_l1
normalize_advantage: true    # per UAV, over the batch's episodes and slots
epochs: 4                    # PPO passes over each batch of train.num_envs whole episodes
minibatch_size: 250          # transitions per gradient step (20 x 50 = 1000 per batch: 4 steps a pass)
max_grad_norm: 40.0          # of all parameters together, as the recipe clips
reward_scale: 0.01
device: cpu
