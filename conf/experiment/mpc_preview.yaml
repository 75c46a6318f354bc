# The MPC that knows the reference schedule, against the causal and clairvoyant bounds.
title: "MPC with preview of the recipe, against the causal and clairvoyant bounds (step case)"
description: >
  `mpc_preview` knows the reference schedule (the step's time and size) over its horizon; `mpc`
  and `mpc_cvxpy` (the same QP in cvxpy) see the reference in force only. No causal controller can
  beat the causal bounds of the case; a controller with preview is bound only by the clairvoyant ones.
runs:
  - name: preview
    command: r2r eval case=step "controllers=[mpc,mpc_preview,mpc_cvxpy,lqr]" figures=false
tables:
  - kind: metrics
    runs: [preview]
    title: "Test Case 2, 10 episodes"
    metrics: [step_mae, step_rmse, rise_time, settling_time, overshoot_pct, adjacent_max_deviation,
              adjacent_settling_time, episode_reward]
  - kind: bounds
    runs: ["bounds:step"]      # the bounds manifest's run (r2r reproduce bounds)
    title: "The bounds of the same case (causal and clairvoyant tracking rows)"
