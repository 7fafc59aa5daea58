#!/usr/bin/env bash
# Regenerates experiments/results/scale19/ (every scheme at N = 10 and 20 (scale.md) and each scheme's cost against N (bench_fleet.*)).
#     bash experiments/reproduce/scale19.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/scale19)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/scale19}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W"/tabular --parts scale_static scale20_static scale_tracker scale20_tracker scale_iql scale20_iql --scale-seeds 3 --jobs 2 --no-report
python experiments/reproduce/paper_comparison.py --out "$W"/deep10 --parts scale_iql scale_vdn scale_gnn_ac --scale-budget 1000 --scale-seeds 1 --scale-deep-seeds 3 --jobs 2 --no-report
python experiments/reproduce/paper_comparison.py --out "$W"/deep20 --parts scale20_vdn scale20_gnn_ac --scale-deep-seeds 3 --jobs 1 --no-report
for d in "$W"/deep10 "$W"/deep20; do python experiments/reproduce/rescore.py "$d" "$d"_behaviour eval.policy=behaviour; done
python experiments/reproduce/scale_table.py "$W" --out experiments/results/scale19/scale.md
python experiments/bench/bench_fleet.py --out experiments/results/scale19/bench_fleet.jsonl > experiments/results/scale19/bench_fleet.txt
