# RA-QAGC (paper Algorithm 1): pre-screen 1000 -> 200, anneal, extract M=100.
defaults:
  - schema
  - _self_

name: ra_qagc
n0: 1000
n_cand: 200
m: 100
prescreen: nominate   # global = the N_cand best single-UAV spots
lam: 0.5
fading_samples: 0     # 0 = J on the mean channel
chains: 32            # 1 = the paper's single run
n_swap: 2
t0: 1.0
rho: 0.9985
i_max: 3000
p_tunnel: 0.05
