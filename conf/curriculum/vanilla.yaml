# Vanilla SAC: one fixed narrow distribution centred at 30 N for the whole run (the paper's
# phase-1 distribution: 27-33 N, 0.0095-0.0105 m/s, step probability 0.1).
defaults:
  - base_curriculum
  - _self_

name: vanilla
description: "Phase-1 distribution for the whole run: 27-33 N, 0.0095-0.0105 m/s, step probability 0.1"
phases:
  - {end: 1.0, tension_range: [27.0, 33.0], velocity_range: [0.0095, 0.0105], step_probability: 0.1}
