# The no-condensation lattice at 100 m spacing: M = 100 cells, king moves plus hover
# (D = 9, 4-9 legal), so a centralised joint action of 3 UAVs has 9^3 = 729 entries
defaults:
  - schema
  - _self_

name: grid
grid_spacing_m: 100.0
