#!/usr/bin/env bash
# Regenerates experiments/results/deep_co_channel/ (the tuned deep learners under channel.interference=co_channel, scenario seeds 0-4).
#     bash experiments/reproduce/deep_co_channel.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep_co_channel)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
# The cheap schemes are not trained again: their co_channel runs (2 learning seeds x scenario
# seeds 0-4) are the committed records of the ten-seed comparison's robustness part (paper10.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep_co_channel}"
export OMP_NUM_THREADS=1
python experiments/reproduce/pick_records.py "$W"/cheap.jsonl.gz experiments/results/paper10/runs.jsonl.gz --where channel.interference=co_channel
python experiments/reproduce/paper_comparison.py --out "$W"/igcvis --parts robust_deep_co_channel --deep-schemes igcvis --robust-scenario-seeds 5 --launcher batched --no-report
python experiments/reproduce/paper_comparison.py --out "$W"/vdn_jutap --parts robust_deep_co_channel --deep-schemes vdn,jutap --robust-scenario-seeds 5 --launcher batched --no-report
python experiments/reproduce/paper_comparison.py --out "$W" --parts robust_yardsticks_co_channel --robust-scenario-seeds 5 --launcher batched --no-report
python -m rl_uav.report experiments/results/deep_co_channel "$W"/cheap.jsonl.gz "$W"/*/robust_deep_co_channel "$W"/robust_yardsticks_co_channel
