defaults:
  - schema
  - _self_

name: kmeans
