#!/usr/bin/env bash
# Regenerates experiments/results/benchmark_full/full.jsonl (docs/performance.md reads it): how long the whole
# `python -m rl_uav.benchmark +experiment=ra_qagc suite=v1 budget=full` takes to score a scheme as a user scores
# a new one: into a fresh store, the committed leaderboards' other runs reused (the normalisers are not rerun),
# every sweep on the batched launcher, the stage-1 graphs cached. A timing bench: say what else ran.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=experiments/results/benchmark_full/full.jsonl
mkdir -p "$(dirname "$OUT")" && rm -f "$OUT"
export OMP_NUM_THREADS=1
python experiments/bench/smoke.py --schemes ra_qagc --suite v1 --budget full --batched --workers 2 --reuse-leaderboard --out "$OUT"
python -m rl_uav.reporting.docs tables
