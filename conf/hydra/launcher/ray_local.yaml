# @package hydra.launcher
# Ray on this machine or a running cluster (hydra-ray-launcher, extra [ray], where ray installs):
#   python -m rl_uav.train -m hydra/launcher=ray_local +experiment=ra_qagc seed=0,1,2
defaults:
  - ray

ray:
  init:
    address: null   # null = start a local Ray; "auto" = join the cluster this node belongs to
  remote:
    num_cpus: 1
