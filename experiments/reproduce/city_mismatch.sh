#!/usr/bin/env bash
# Regenerates experiments/results/city_mismatch/ (records.json and table.md; docs/findings/cities.md reads them)
# from nothing, then the docs' generated regions.
#     bash experiments/reproduce/city_mismatch.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
python experiments/studies/city_mismatch.py --out experiments/results/city_mismatch
python -m rl_uav.reporting.docs tables
