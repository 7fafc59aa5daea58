#!/usr/bin/env bash
# Regenerates experiments/results/deep_scenario0/ (the deep learners beside IQL on scenario seed 0, 3 learning seeds).
#     bash experiments/reproduce/deep_scenario0.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_scenario0)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_scenario0}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts main deep deep_ra_qagc --seeds 3 --scenario-seeds 1 --deep-seeds 3 --deep-scenario-seeds 1 --jobs 2 --no-report
python -m rl_uav.report experiments/results/deep_scenario0 "$W"/deep "$W"/deep_ra_qagc \
    "$W"/main/+experiment=ra_qagc,scenario.seed=0,seed=* "$W"/main/+experiment=iql_grid,scenario.seed=0,seed=*
