#!/usr/bin/env bash
# Regenerates experiments/results/sweep_dqn/ (the first tuning sweep of the joint DQN (JUTAP): learning rate x epsilon schedule, scenario seed 0).
#     bash experiments/reproduce/sweep_dqn.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/sweep_dqn)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/sweep_dqn}"
export OMP_NUM_THREADS=1
python -m rl_uav.train -m +algo=dqn algo.lr=2.5e-4,5e-4,1e-3 algo.eps_decay_episodes=2500,5000 train.resume=auto hydra.sweep.dir="$W"
python -m rl_uav.report experiments/results/sweep_dqn "$W"
