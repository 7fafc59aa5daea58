# @package hydra.launcher
# Parallel jobs on this machine (hydra-joblib-launcher, extra [launchers]):
#   OMP_NUM_THREADS=1 python -m rl_uav.train -m hydra/launcher=local +experiment=ra_qagc,gc_kmeans seed=0,1,2
# n_jobs -1 = one job per core; OMP_NUM_THREADS=1 keeps each job to one thread
defaults:
  - joblib

n_jobs: -1
