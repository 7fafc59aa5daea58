defaults:
  - schema
  - _self_

name: random
