#!/usr/bin/env bash
# Regenerates experiments/results/paper10_headline/ (the paper comparison's headline pair, RA-QAGC and GC-km,
# over learning seeds 0-2 x scenario seeds 0-9 at the default settings, with the yardsticks static_best, its
# hold from slot 0 and the clairvoyant tracker on the same scenarios), with every job's record (runs.jsonl.gz).
#     bash experiments/reproduce/paper10_headline.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/paper10_headline)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/paper10_headline}"
SEEDS=(seed=0,1,2 scenario.seed=0,1,2,3,4,5,6,7,8,9 train.resume=auto train.progress=false)
python -m rl_uav.train -m +experiment=ra_qagc,gc_kmeans "${SEEDS[@]}" hydra.sweep.dir="$W"/main
python -m rl_uav.train -m +experiment=static_best,static_best_hold,tracker seed=0 scenario.seed=0,1,2,3,4,5,6,7,8,9 \
    train.resume=auto train.progress=false hydra.sweep.dir="$W"/yardsticks
python -m rl_uav.report experiments/results/paper10_headline "$W"/main "$W"/yardsticks
