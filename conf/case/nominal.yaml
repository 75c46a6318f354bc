# Test Case 1: 30 N on every section, v0 = 0.01 m/s, 500 steps, noise on.
defaults:
  - base_case
  - _self_

name: nominal
description: "Test Case 1: constant 30 N tension reference, inlet 0.01 m/s"
reference:
  tension: 30.0
  v0: 0.01
  steps: []
n_episodes: 10
seed: 2024
stepped_section: null
