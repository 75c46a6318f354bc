# Test Case 2: section 2 from 20 N to 40 N at t = 0.5 s, sections 1 and 3 at 30 N, starting at
# the equilibrium of the initial reference, inlet 0.01 m/s.
defaults:
  - base_case
  - _self_

name: step
description: "Test Case 2: section 2 tension step 20 N -> 40 N at t = 0.5 s"
# N-agnostic: every span starts at 30 N, a step at t = 0 puts section 2 at 20 N (the initial
# reference, so the episode starts at its equilibrium), then 40 N from t = 0.5 s. Works for any
# plant with N >= 2 sections (plant=six_section too).
reference:
  tension: 30.0
  v0: 0.01
  steps:
    - {time: 0.0, section: 2, value: 20.0, target: tension}
    - {time: 0.5, section: 2, value: 40.0, target: tension}
n_episodes: 10
seed: 2024
stepped_section: 2
metrics:
  settling_band_pct: 2.0   # settling band: 2 % of the step size (0.4 N)
  rise_low_pct: 10.0
  rise_high_pct: 90.0
  adjacent_band: 0.1       # N, band for the other sections' disturbance settling time
# The paper's Table 3 (means over 10 episodes), quoted as the paper's, not ours.
paper:
  sac: {step_mae: 0.336, step_rmse: 0.398, rise_time: 0.12, settling_time: 0.31, overshoot_pct: 2.3, adjacent_max_deviation: 0.82, adjacent_settling_time: 0.28}
  mpc: {step_mae: 0.510, step_rmse: 0.628, rise_time: 0.18, settling_time: 0.52, overshoot_pct: 8.7, adjacent_max_deviation: 1.54, adjacent_settling_time: 0.61}
  lqr: {step_mae: 0.347, step_rmse: 0.441, rise_time: 0.15, settling_time: 0.38, overshoot_pct: 5.1, adjacent_max_deviation: 1.18, adjacent_settling_time: 0.45}
