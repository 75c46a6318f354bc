# The paper's laboratory line (Table 1): three driven rollers, uniform 1 m spans. Every value is
# the default of r2r_toolkit.plant.PlantParams (stated there once, with units):
# E 2e8 Pa, A 1.2e-5 m^2 (EA = 2400 N), R 0.04 m, J 0.95 kg m^2, f_b 10 N m s/rad, L 1 m,
# dt 0.01 s, T_in = T_out = 0 N, Euler, one substep. `r2r plant` prints them with the equilibrium.
defaults:
  - base_plant
  - _self_

name: three_section
