#!/usr/bin/env bash
# Regenerates experiments/results/deep_scenario0/ (the deep learners beside IQL on scenario seed 0, 3 learning seeds; iGCVis on the RA-QAGC graph).
#     bash experiments/reproduce/deep_scenario0.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_scenario0)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
# IQL's runs are the committed records of the ten-seed comparison (paper10_headline.sh); the deep
# runs on the grid are deep17's jobs of scenario seed 0 (the same by setting hash).
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_scenario0}"
export OMP_NUM_THREADS=1
python experiments/reproduce/pick_records.py "$W"/iql.jsonl.gz experiments/results/paper10_headline/runs.jsonl.gz --scenario-seeds 0 --schemes ra_qagc,iql_grid
python experiments/reproduce/paper_comparison.py --out "$W" --parts deep deep_ra_qagc --deep-schemes igcvis,jutap --deep-seeds 3 --deep-scenario-seeds 1 --launcher batched --no-report
python -m rl_uav.report experiments/results/deep_scenario0 "$W"/iql.jsonl.gz "$W"/deep "$W"/deep_ra_qagc
