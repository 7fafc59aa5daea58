# @package hydra.launcher
# SLURM through submitit (hydra-submitit-launcher, extra [launchers]):
#   python -m rl_uav.train -m hydra/launcher=slurm hydra.launcher.partition=<yours> \
#     +experiment=igcvis,jutap seed=0,1,2,3,4 scenario.seed=0,1,2 train.resume=auto
# One job per task, CPU only (the learners are small; set gpus_per_node=1 and algo.device=cuda
# for the deep ones where GPUs are free). train.resume=auto: a preempted job resumes when resubmitted.
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 2
tasks_per_node: 1
mem_gb: 8
nodes: 1
array_parallelism: 64
