#!/usr/bin/env bash
# A venv of its own for BenchMARL beside rl_uav.
#
# BenchMARL 1.5.2 requires torchrl>=0.10,<0.12 and rl_uav torchrl>=0.15,<0.16; 1.5.1's
# metadata (torchrl~=0.10) admits 0.15 but it imports torchrl.collectors.SyncDataCollector,
# which torchrl 0.15 no longer has; earlier releases pin torchrl 0.8 and below. So no pair of
# releases shares one venv, and this one holds torch 2.13.0, torchrl 0.11.1, BenchMARL 1.5.2,
# rl_uav's other dependencies, and rl_uav itself installed without its dependencies
# (GraphEnv and make_env run on torchrl 0.11.1; see docs/integrations.md).
#
#   bash experiments/integrations/benchmarl_venv.sh [VENV_DIR]      (default: ../benchmarl_venv)
#   EDITABLE=1 bash experiments/integrations/benchmarl_venv.sh ...  (rl_uav from this tree, editable)
#   EDITABLE=1 ..., then from the tree: RL_UAV_REQUIRE_BENCHMARL=1 VENV_DIR/bin/python -m pytest -p no:xdist -o addopts="" \
#       tests/test_integrations.py -k benchmarl        (what .ci/run does; the variable makes a missing BenchMARL a failure)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
VENV=${1:-$ROOT/../benchmarl_venv}
PY=${PYTHON:-python3.11}
"$PY" -m venv "$VENV"
pip() { "$VENV/bin/python" -m pip "$@"; }
# torch named in every install: else BenchMARL's torchvision pulls the newest torch (and its CUDA wheels)
TORCH="torch==2.13.0"
pip install -q "$TORCH"
pip install -q "$TORCH" "torchrl==0.11.1" "benchmarl==1.5.2"
# rl_uav's dependencies less torch, torchrl and tensordict (their ranges are the ones that differ)
pip install -q "$TORCH" "hydra-core>=1.3,<1.4" "tensorboard>=2.14" "numpy>=1.24" "scikit-learn>=1.3" "matplotlib>=3.7" "tqdm>=4.60" \
    "safetensors>=0.4" "scipy>=1.10" "pyyaml>=6" "pytest>=7.4"
if [ "${EDITABLE:-0}" = 1 ]; then
  pip install -q "setuptools>=68" wheel
  pip install -q --no-deps --no-build-isolation -e "$ROOT"
else
  pip install -q --no-deps "$ROOT"
fi
# checked from outside the tree, so the installed rl_uav is the one imported (the tree's rl_uav/
# has no conf/: it is mapped in by the install)
(cd "$VENV" && "$VENV/bin/python" -c "import benchmarl, torchrl, rl_uav.integrations.benchmarl as b; print('BenchMARL venv ready: torchrl', torchrl.__version__, '| tasks:', ', '.join(t.name for t in b.RlUavTask))")
