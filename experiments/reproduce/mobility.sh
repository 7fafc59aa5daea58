#!/usr/bin/env bash
# Regenerates experiments/results/mobility/ (the yardsticks and the tabular learners on the moving-user presets paper_mobile and migration:
# IQL with the slot in its state, with its reward on the mean channel (the waypoint or the phase of the cycle as its state), and
# with visit-count step sizes), with every job's record (runs.jsonl.gz). The IQL jobs of one setting train as one batch.
#     bash experiments/reproduce/mobility.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/mobility)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/mobility}"
export OMP_NUM_THREADS=1
python -m rl_uav.train -m +experiment=static_best,static_best_hold,tracker,oracle scenario=paper_mobile,migration \
    scenario.seed=0,1,2 seed=0 train.resume=auto hydra.sweep.dir="$W"/yardsticks hydra/launcher=batched
python -m rl_uav.train -m +experiment=ra_qagc algo.state=waypoint_time scenario=paper_mobile,migration scenario.seed=0,1,2 seed=0 \
    train.resume=auto hydra.sweep.dir="$W"/iql_time hydra/launcher=batched
python -m rl_uav.train -m +experiment=ra_qagc algo.reward_channel=mean algo.state=waypoint,waypoint_phase scenario=paper_mobile,migration \
    scenario.seed=0,1,2 seed=0 train.resume=auto hydra.sweep.dir="$W"/iql_mean hydra/launcher=batched
python -m rl_uav.train -m +experiment=ra_qagc algo.reward_channel=mean algo.step_size=visits algo.state=waypoint,waypoint_phase \
    scenario=paper_mobile scenario.seed=0,1,2 seed=0 train.resume=auto hydra.sweep.dir="$W"/iql_visits hydra/launcher=batched
python -m rl_uav.report experiments/results/mobility "$W"/yardsticks "$W"/iql_time "$W"/iql_mean "$W"/iql_visits
