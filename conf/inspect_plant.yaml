# `r2r plant`: the nominal equilibrium and linearisation of a plant.
defaults:
  - plant: three_section
  - task: paper
  - _self_

tension: 30.0   # N, operating tension: one value for every span, or a list of N (one per span)
v0: 0.01        # m/s, inlet velocity
