#!/usr/bin/env bash
# Regenerates experiments/results/paper10_headline/ (the paper comparison's main part: the eight cheap schemes,
# the paper's five with optimal static, static RA-QAGC and IQL on grid, over learning seeds 0-2 x scenario
# seeds 0-9 at the default settings, with the yardsticks static_best, its hold from slot 0 and the clairvoyant
# tracker on the same scenarios), with every job's record (runs.jsonl.gz). The jobs of one scheme train in
# one process (hydra/launcher=batched: the same results as separate jobs, to the last digit).
#     bash experiments/reproduce/paper10_headline.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/paper10)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one; paper10.sh's first
# command makes the same jobs in the same SCRATCH, so either script reuses the other's.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/paper10}"
export OMP_NUM_THREADS=1
python experiments/reproduce/paper_comparison.py --out "$W" --parts main yardsticks --seeds 3 --scenario-seeds 10 --launcher batched --no-report
python -m rl_uav.report experiments/results/paper10_headline "$W"/main "$W"/yardsticks
