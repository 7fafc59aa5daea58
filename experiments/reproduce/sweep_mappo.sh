#!/usr/bin/env bash
# Regenerates experiments/results/sweep_mappo/ (the held-out sweep of MAPPO, docs/learners/mappo.md: learning rate x
# entropy coefficient with agent ids, and agent ids off at one setting; scenario seed 100 only, 1000 episodes, one job
# at a time; IQL on the same grid at the same budget beside them, for its score and its training time).
#     bash experiments/reproduce/sweep_mappo.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/sweep_mappo)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/sweep_mappo}"
export OMP_NUM_THREADS=1
COMMON=(scenario.seed=100 seed=0 train.episodes=1000 train.progress=false logger.figures=false train.resume=auto hydra.sweep.dir="$W")
python -m rl_uav.train -m +experiment=mappo algo.agent_id=true algo.lr=3e-4,1e-3 algo.entropy_coef=0.001,0.01 "${COMMON[@]}"
python -m rl_uav.train -m +experiment=mappo algo.agent_id=false algo.lr=1e-3 algo.entropy_coef=0.01 "${COMMON[@]}"
python -m rl_uav.train -m +experiment=iql_grid algo.eps_decay_episodes=1000 "${COMMON[@]}"
python -m rl_uav.report experiments/results/sweep_mappo "$W"
