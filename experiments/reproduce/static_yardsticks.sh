#!/usr/bin/env bash
# Regenerates experiments/results/static_yardsticks/ (IQL against the yardsticks with static users, scenario seeds 0-2).
#     bash experiments/reproduce/static_yardsticks.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/static_yardsticks)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one. The batched launcher
# trains the learning seeds of each scenario as one batch (results identical to separate jobs).
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/static_yardsticks}"
export OMP_NUM_THREADS=1
python -m rl_uav.train -m hydra/launcher=batched +experiment=static_best,static_best_hold,tracker scenario.seed=0,1,2 seed=0 train.resume=auto hydra.sweep.dir="$W"/yardsticks
python -m rl_uav.train -m hydra/launcher=batched +experiment=ra_qagc algo.reward_channel=mean scenario.seed=0,1,2 seed=0,1,2 train.resume=auto hydra.sweep.dir="$W"/iql_mean
python -m rl_uav.train -m +experiment=ra_qagc algo.reward_channel=mean algo.step_size=visits scenario.seed=0,1,2 seed=0,1,2 \
    train.resume=auto hydra.sweep.dir="$W"/iql_visits
python -m rl_uav.report experiments/results/static_yardsticks "$W"/yardsticks "$W"/iql_mean "$W"/iql_visits
