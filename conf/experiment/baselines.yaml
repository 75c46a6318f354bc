# The model-based baselines and the feed-forward on the paper's two test cases
# (schema: r2r_toolkit/reporting/experiments.py; `r2r reproduce baselines`).
title: "Baselines on both test cases, 10 episodes"
description: >
  The tuned LQR (with and without the EMA-filter model), the condensed MPC, the PI and the
  feed-forward alone, each case's 10 seeded episodes (the same noise for every controller).
  Test Case 1 holds the nominal 30 N; Test Case 2 steps section 2 from 20 N to 40 N.
runs:
  - name: nominal
    command: r2r eval case=nominal "controllers=[lqr,lqr_ema,mpc,pi,feedforward]" figures=false
  - name: step
    command: r2r eval case=step "controllers=[lqr,lqr_ema,mpc,pi,feedforward]" figures=false
tables:
  - kind: metrics
    runs: [nominal]
    title: "Test Case 1 (nominal)"
    metrics: [episode_reward, tension_mae, tension_rmse, velocity_mae, velocity_rmse, control_smoothness]
  - kind: metrics
    runs: [step]
    title: "Test Case 2 (step 20 -> 40 N on section 2)"
    metrics: [step_mae, step_rmse, rise_time, settling_time, overshoot_pct, adjacent_max_deviation,
              adjacent_settling_time, episode_reward]
