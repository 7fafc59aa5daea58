#!/usr/bin/env bash
# Regenerates experiments/results/mobility_deep/ (the tuned deep learners on the moving-user presets paper_mobile and migration, beside the yardsticks).
#     bash experiments/reproduce/mobility_deep.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/mobility_deep)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/mobility_deep}"
export OMP_NUM_THREADS=1
python -m rl_uav.train -m +experiment=igcvis,vdn,jutap scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/deep
python experiments/reproduce/rescore.py "$W"/deep "$W"/deep_behaviour eval.policy=behaviour
python -m rl_uav.train -m +experiment=static_best,static_best_hold,tracker,oracle scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 \
    train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/yardsticks
python -m rl_uav.train -m +experiment=static_best,static_best_hold,tracker graph=grid_coarse scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 \
    train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/yardsticks_grid
python -m rl_uav.train -m +experiment=ra_qagc algo.reward_channel=mean scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 \
    train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/iql_mean
python -m rl_uav.train -m +experiment=ra_qagc algo.state=waypoint_time scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 \
    train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/iql_time
python -m rl_uav.report experiments/results/mobility_deep "$W"/deep "$W"/deep_behaviour \
    "$W"/yardsticks "$W"/yardsticks_grid "$W"/iql_mean "$W"/iql_time
