# Test Case 2: section 2 from 20 N to 40 N at t = 0.5 s, sections 1 and 3 at 30 N, starting at
# the equilibrium of the initial reference, inlet 0.01 m/s.
defaults:
  - base_case
  - _self_

name: step
description: "Test Case 2: section 2 tension step 20 N -> 40 N at t = 0.5 s"
reference:
  tension: [30.0, 20.0, 30.0]
  v0: 0.01
  steps:
    - {time: 0.5, section: 2, value: 40.0, target: tension}
n_episodes: 10
seed: 2024
stepped_section: 2
