#!/usr/bin/env bash
# Regenerates experiments/results/batched_runs/batched.jsonl (docs/batched_runs.md: R runs in one process
# against R separate jobs, every batched scheme). Run it alone on the machine: it is a timing.
#     bash experiments/reproduce/batched_runs.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=experiments/results/batched_runs/batched.jsonl
mkdir -p "$(dirname "$OUT")"
: > "$OUT"
export OMP_NUM_THREADS=1
python experiments/bench/batched.py --scheme ra_qagc --runs 1,5 --json "$OUT"
python experiments/bench/batched.py --scheme ra_qagc --runs 1,15 --scenario-seeds 5 --json "$OUT"
python experiments/bench/batched.py --scheme jutap --runs 1,5,15 --scenario-seeds 5 --episodes 200 --json "$OUT"
python experiments/bench/batched.py --scheme vdn --runs 1,5 --episodes 400 --json "$OUT"
python experiments/bench/batched.py --scheme qmix --runs 1,5 --episodes 400 --json "$OUT"
