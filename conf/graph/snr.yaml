# GC-SNRP: users nominate their best-SNR candidates (equal votes), M waypoints by votes;
# deployment = max interference-free sum_k log2(1 + SNR) over them
defaults:
  - schema
  - _self_

name: snr
