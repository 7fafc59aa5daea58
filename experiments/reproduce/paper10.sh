#!/usr/bin/env bash
# Regenerates experiments/results/paper10/ (the paper comparison over ten scenario seeds: the headline, the claims, the robustness settings).
#     bash experiments/reproduce/paper10.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/paper10)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/paper10}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts main yardsticks --seeds 3 --scenario-seeds 10 --launcher batched --no-report
python experiments/reproduce/paper_comparison.py --out "$W" --parts robust_co_channel robust_alpha_0.8 robust_alpha_1.0 robust_prescreen_global robust_chains_1 \
    --robust-seeds 2 --robust-scenario-seeds 5 --launcher batched --no-report
python -m rl_uav.report experiments/results/paper10 "$W"/main "$W"/yardsticks "$W"/robust_*
