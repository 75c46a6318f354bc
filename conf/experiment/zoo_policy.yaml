# The shipped policy zoo:three_phase_s43 (r2r zoo) scored beside the baselines.
title: "The zoo policy zoo:three_phase_s43 beside the baselines, 10 episodes"
description: >
  `sac` is the zoo's actor `zoo:three_phase_s43` (the fast SAC, three-phase curriculum, seed 43),
  scored by the same harness on the same seeded episodes as the baselines.
runs:
  - name: nominal
    command: r2r eval case=nominal "controllers=[sac,lqr,mpc,pi,feedforward]" checkpoint=zoo:three_phase_s43 figures=false
  - name: step
    command: r2r eval case=step "controllers=[sac,lqr,mpc,pi,feedforward]" checkpoint=zoo:three_phase_s43 figures=false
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
