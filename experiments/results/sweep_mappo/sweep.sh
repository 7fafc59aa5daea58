#!/bin/bash
# The held-out sweep of MAPPO (docs/learners/mappo.md): the tuning scenario seed 100 only, one
# job at a time (Hydra's basic launcher), at a fifth of the budget (1000 episodes), and IQL on the
# same grid at the same budget (its epsilon schedule shortened to it) for the time beside it.
#   SWEEP=multirun/sweep_mappo bash experiments/results/sweep_mappo/sweep.sh
#   python -m rl_uav.report $SWEEP      (results.md, results.csv, runs.jsonl.gz)
set -e
export OMP_NUM_THREADS=1 RL_WARNINGS=0 PYTHONWARNINGS=ignore
SWEEP=${SWEEP:-multirun/sweep_mappo}
COMMON="scenario.seed=100 seed=0 train.episodes=1000 train.progress=false logger.figures=false hydra.sweep.dir=$SWEEP"
python -m rl_uav.train -m +experiment=mappo algo.agent_id=true algo.lr=3e-4,1e-3 algo.entropy_coef=0.001,0.01 $COMMON
python -m rl_uav.train -m +experiment=mappo algo.agent_id=false algo.lr=1e-3 algo.entropy_coef=0.01 $COMMON
python -m rl_uav.train -m +experiment=iql_grid algo.eps_decay_episodes=1000 $COMMON
