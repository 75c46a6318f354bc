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
# The paper's Table 2 (means over 10 episodes), quoted as the paper's, not ours.
paper:
  sac: {episode_reward: 4.9809, tension_mae: 0.0036, tension_rmse: 0.0041, velocity_mae: 0.000130, velocity_rmse: 0.000140}
  mpc: {episode_reward: 4.6883, tension_mae: 0.0154, tension_rmse: 0.0193, velocity_mae: 0.000149, velocity_rmse: 0.000155}
  lqr: {episode_reward: 4.7129, tension_mae: 0.0182, tension_rmse: 0.0236, velocity_mae: 0.000132, velocity_rmse: 0.000140}
