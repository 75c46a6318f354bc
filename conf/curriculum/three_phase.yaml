# The paper's three-phase curriculum (Sec. 2.5, appendix): phase i holds while the training
# progress p = timestep / total_timesteps is below its `end`.
defaults:
  - base_curriculum
  - _self_

name: three_phase
description: "Paper: 27-33 N -> 25-35 N -> 20-40 N, step probability 0.1 -> 0.2 -> 0.3"
phases:
  - {end: 0.4, tension_range: [27.0, 33.0], velocity_range: [0.0095, 0.0105], step_probability: 0.1}
  - {end: 0.8, tension_range: [25.0, 35.0], velocity_range: [0.009, 0.011], step_probability: 0.2}
  - {end: 1.0, tension_range: [20.0, 40.0], velocity_range: [0.008, 0.012], step_probability: 0.3}
