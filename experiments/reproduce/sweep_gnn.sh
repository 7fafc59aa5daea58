#!/usr/bin/env bash
# Regenerates experiments/results/sweep_gnn/ (the first tuning sweep of gnn_ac (iGCVis): learning rate x entropy coefficient, 2000 episodes, scenario seed 0).
#     bash experiments/reproduce/sweep_gnn.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/sweep_gnn)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/sweep_gnn}"
export OMP_NUM_THREADS=1
python -m rl_uav.train -m +algo=gnn_ac algo.lr=3e-4,1e-3 algo.entropy_coef=0.001,0.01 train.episodes=2000 train.resume=auto hydra.sweep.dir="$W"
python -m rl_uav.report experiments/results/sweep_gnn "$W"
