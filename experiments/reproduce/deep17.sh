#!/usr/bin/env bash
# Regenerates experiments/results/deep17/ (the tuned deep learners on scenario seeds 0-4 beside the cheap schemes and the yardsticks).
#     bash experiments/reproduce/deep17.sh [SCRATCH]      (SCRATCH: where the jobs go; default runs/deep17)
# A rerun skips finished jobs (train.resume=auto), so it continues an interrupted one.
# The cheap schemes and the yardsticks are not trained again: their runs on scenario seeds 0-4
# are the committed records of the ten-seed comparison (paper10_headline.sh makes them).
# The deep jobs are the default +experiment=<scheme> jobs, the same (by setting hash) as the
# benchmark's suite-v2 `paper` runs: copied into SCRATCH/<scheme>/deep/ under the sweep's names,
# they are skipped as finished.
set -euo pipefail
cd "$(dirname "$0")/../.."
W="${1:-runs/deep17}"
export OMP_NUM_THREADS=1
python experiments/reproduce/pick_records.py "$W"/cheap_and_yardsticks.jsonl.gz experiments/results/paper10_headline/runs.jsonl.gz --scenario-seeds 0-4
for scheme in igcvis vdn jutap; do
    python experiments/reproduce/paper_comparison.py --out "$W/$scheme" --parts deep --deep-schemes "$scheme" --deep-seeds 3 --deep-scenario-seeds 5 --launcher batched --no-report
done
python -m rl_uav.train -m +experiment=static_best graph=grid_coarse scenario.seed=0,1,2,3,4 seed=0 train.resume=auto hydra/launcher=batched hydra.sweep.dir="$W"/grid_yardstick
for d in igcvis vdn jutap; do python experiments/reproduce/rescore.py "$W/$d/deep" "$W/$d/deep_behaviour" eval.policy=behaviour; done
python -m rl_uav.report experiments/results/deep17 "$W"/cheap_and_yardsticks.jsonl.gz "$W"/grid_yardstick "$W"/*/deep "$W"/*/deep_behaviour
