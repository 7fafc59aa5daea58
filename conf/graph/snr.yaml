defaults:
  - schema
  - _self_

name: snr
