defaults:
  - schema
  - _self_

name: grid
