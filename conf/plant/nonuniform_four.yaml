# A non-uniform four-section line: unequal spans and a heavier last roller (an example of
# per-span / per-roller parameters; not from the paper).
defaults:
  - three_section
  - _self_

name: nonuniform_four
n_sections: 4
L: [0.8, 1.0, 1.5, 1.2]      # m, one per span
J: [0.95, 0.95, 0.95, 1.40]  # kg m^2, one per roller
R: [0.04, 0.04, 0.04, 0.05]  # m, one per roller
