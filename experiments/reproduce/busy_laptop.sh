#!/usr/bin/env bash
# The busy-laptop benches behind docs/performance.md: the main job and one run of each deep
# scheme alone and beside CPU-bound neighbours (torch's default threads vs the thread policy),
# and how fast each kind of bad command is answered. Timing benches: run them on an otherwise
# idle machine, one at a time (each takes a few minutes on 2 cores; the old policy beside 4
# neighbours is the slow part).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=experiments/results/busy_laptop
mkdir -p "$OUT"
python experiments/bench/contention.py --episodes 300 --neighbours 0 1 2 4 --repeats 3 --jsonl "$OUT/contention_iql.jsonl" +algo=iql
for scheme in jutap igcvis vdn mappo; do
    python experiments/bench/contention.py --episodes 40 --neighbours 0 2 --repeats 2 --jsonl "$OUT/contention_$scheme.jsonl" +experiment=$scheme
done
python experiments/bench/bad_input.py --repeats 3 --jsonl "$OUT/bad_input_warm.jsonl"
python experiments/bench/bad_input.py --repeats 3 --cold --jsonl "$OUT/bad_input_cold.jsonl"
python -m rl_uav.reporting.docs tables
