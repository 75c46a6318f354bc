# Domain randomisation: the paper's phase-3 (full envelope) distribution from the first step.
defaults:
  - base_curriculum
  - _self_

name: domain_randomization
description: "Phase-3 distribution for the whole run: 20-40 N, 0.008-0.012 m/s, step probability 0.3"
phases:
  - {end: 1.0, tension_range: [20.0, 40.0], velocity_range: [0.008, 0.012], step_probability: 0.3}
