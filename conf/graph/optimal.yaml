defaults:
  - schema
  - _self_

name: optimal
