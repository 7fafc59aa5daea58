#!/usr/bin/env bash
# Regenerates experiments/results/deep_alpha/ (the tuned deep learners under channel.alpha_ol=0.8 and 1.0, scenario seeds 0-4).
#     bash experiments/reproduce/deep_alpha.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_alpha)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
# The cheap schemes are not trained again: their runs under both settings (2 learning seeds x
# scenario seeds 0-4) are the committed records of the ten-seed comparison's robustness parts (paper10.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_alpha}"
export OMP_NUM_THREADS=1
python experiments/reproduce/pick_records.py "$W"/cheap.jsonl.gz experiments/results/paper10/runs.jsonl.gz --where channel.alpha_ol=0.8,1.0
python experiments/reproduce/paper_comparison.py --out "$W"/igcvis --parts robust_deep_alpha_0.8 robust_deep_alpha_1.0 --deep-schemes igcvis --robust-scenario-seeds 5 --launcher batched --no-report
python experiments/reproduce/paper_comparison.py --out "$W"/vdn_jutap --parts robust_deep_alpha_0.8 robust_deep_alpha_1.0 --deep-schemes vdn,jutap --robust-scenario-seeds 5 --launcher batched --no-report
python experiments/reproduce/paper_comparison.py --out "$W" --parts robust_yardsticks_alpha_0.8 robust_yardsticks_alpha_1.0 --robust-scenario-seeds 5 --launcher batched --no-report
python -m rl_uav.report experiments/results/deep_alpha "$W"/cheap.jsonl.gz "$W"/*/robust_deep_alpha_* "$W"/robust_yardsticks_alpha_*
