# The paper's laboratory line (Table 1): three driven rollers, uniform 1 m spans.
defaults:
  - base_plant
  - _self_

name: three_section
n_sections: 3
E: 2.0e8        # Pa
A: 1.2e-5       # m^2  (EA = 2400 N)
R: 0.04         # m
J: 0.95         # kg m^2
f_b: 10.0       # N m s/rad
L: 1.0          # m
dt: 0.01        # s
T_in: 0.0       # N, tension entering span 1 (the paper leaves it implicit)
T_out: 0.0      # N, tension beyond the last roller
integrator: euler
substeps: 1
