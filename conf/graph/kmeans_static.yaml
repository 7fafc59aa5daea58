defaults:
  - schema
  - _self_

name: kmeans_static
