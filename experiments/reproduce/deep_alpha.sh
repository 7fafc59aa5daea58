#!/usr/bin/env bash
# Regenerates experiments/results/deep_alpha/ (the tuned deep learners under channel.alpha_ol=0.8 and 1.0, scenario seeds 0-4).
#     bash experiments/reproduce/deep_alpha.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_alpha)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_alpha}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts robust_alpha_0.8 robust_alpha_1.0 robust_deep_alpha_0.8 robust_deep_alpha_1.0 \
    robust_yardsticks_alpha_0.8 robust_yardsticks_alpha_1.0 --deep-schemes igcvis,vdn,jutap --robust-seeds 2 --robust-scenario-seeds 5 --jobs 1 --no-report
python -m rl_uav.report experiments/results/deep_alpha "$W"/robust_alpha_* "$W"/robust_deep_alpha_* "$W"/robust_yardsticks_alpha_*
