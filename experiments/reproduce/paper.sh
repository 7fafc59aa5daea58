#!/usr/bin/env bash
# Regenerates experiments/results/paper/ (the first paper comparison: 3 scenario seeds x 5 learning seeds, with the deep schemes).
#     bash experiments/reproduce/paper.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/paper)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/paper}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts main deep deep_ra_qagc robust_co_channel robust_alpha_0.8 robust_alpha_1.0 robust_prescreen_global \
    robust_chains_1 --seeds 5 --scenario-seeds 3 --deep-seeds 5 --deep-scenario-seeds 3 --robust-seeds 2 --robust-scenario-seeds 3 --jobs 2 --no-report
# (the committed report also holds one RA-QAGC run on hotspot_cycle from a part that no longer exists)
python -m rl_uav.report experiments/results/paper "$W"/main "$W"/deep "$W"/deep_ra_qagc "$W"/robust_*
