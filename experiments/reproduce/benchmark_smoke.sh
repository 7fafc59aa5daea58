#!/usr/bin/env bash
# Regenerates experiments/results/benchmark_smoke/smoke.jsonl (docs/performance.md reads it): how long
# `python -m rl_uav.benchmark +experiment=NAME budget=smoke` takes on suite v2, per scheme, and for RA-QAGC
# with every sweep in one process against a process per sweep, side by side. A timing bench: run it on an
# otherwise idle machine (about 15 minutes on 2 cores), after one smoke run has cached the stage-1 graphs.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=experiments/results/benchmark_smoke/smoke.jsonl
mkdir -p "$(dirname "$OUT")" && rm -f "$OUT"
export OMP_NUM_THREADS=1
python experiments/bench/smoke.py --schemes mappo static_best --out "$OUT"
python experiments/bench/smoke.py --schemes ra_qagc --per-sweep --out "$OUT"
python -m rl_uav.reporting.docs tables
