#!/usr/bin/env bash
# Regenerates experiments/results/deep_co_channel/ (the tuned deep learners under channel.interference=co_channel, scenario seeds 0-4).
#     bash experiments/reproduce/deep_co_channel.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_co_channel)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_co_channel}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts robust_co_channel robust_deep_co_channel robust_yardsticks_co_channel --deep-schemes igcvis,vdn,jutap \
    --robust-seeds 2 --robust-scenario-seeds 5 --jobs 1 --no-report
python -m rl_uav.report experiments/results/deep_co_channel "$W"/robust_co_channel "$W"/robust_deep_co_channel "$W"/robust_yardsticks_co_channel
