# @package hydra.launcher
# The SLURM path tried on this machine: submitit runs each job as a local subprocess
#   python -m rl_uav.train -m hydra/launcher=slurm_local +experiment=random,kmeans seed=0,1
defaults:
  - submitit_local

timeout_min: 60
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
