# GVis&Comm-style GNN actor-critic (PPO), on the 100 m grid by default; the actor scores
# each legal next waypoint from its own features, so it also runs on condensed graphs.
# Tuned on the held-out scenario seeds 100-102 (README: "Tuning the deep learners").
defaults:
  - gnn_ac_schema
  - override /graph@_global_.graph: grid_coarse
  - _self_

name: gnn_ac
hidden: 64
lr: 1.0e-3
lr_end: 0.1                       # linear decay to lr x lr_end over the budget
anneal_episodes: 5000              # = the default budget; fixed, so a run extended by train.resume keeps its schedule
adam_eps: 1.0e-5
gamma: 0.95
gae_lambda: 0.95
clip_epsilon: 0.2
entropy_coef: 0.01
critic_coef: 0.5
epochs: 2                         # PPO passes over each batch (tuned: 2 beat 4 on held-out scenarios, README)
minibatch_size: 500
reward_scale: 0.01
grad_clip: 1.0                    # the actor's gradient norm
critic_grad_clip: 10.0            # the critic's, on its own
agent_id: false                   # the actor reads a one-hot of the UAV's index (MAPPO's agent id): co-located UAVs can part
coverage: false                   # links also carry the gain above the best other UAV's to that user (which users a move takes over)
teacher: none                     # static_best: kickstart from the planner's moves in the learner's own states (training only)
teacher_coef: 1.0                 # the teacher's cross-entropy weight at first, falling linearly to 0 ...
teacher_episodes: 2500            # ... at this episode; PPO alone after it
teacher_epochs: 0                 # DAgger: more passes of the cross-entropy alone per batch (actor only) while the teacher weighs
teacher_replay: 0                 # with action=deployment: the teacher-forced passes draw from the last this-many labelled layouts ...
teacher_replay_batch: 64          # ... this many at a time (0 above: the batch's own rows)
action: move                      # target: pick any waypoint of the map to head for (needs global_view=true); the move is a fewest-hop path there;
                                  # deployment: pick the fleet's N waypoints one after another from the users, assigned to UAVs by fewest hops
map_layers: 0                     # with global_view: self-attention layers over the map's waypoints (a transformer encoder)
deployment_layers: 3              # with action=deployment: the transformer layers of its encoder over the waypoints
deployment_marginal: false        # with action=deployment: each pick also reads the users every waypoint would add to the picks so far
device: cpu
