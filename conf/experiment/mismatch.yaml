# Robustness: the design-line controllers (and the zoo policy) on lines they were not designed for.
title: "Model mismatch and load disturbance"
description: >
  10 episodes per case, the same seeds for every controller; `sac` is `zoo:three_phase_s43`
  (trained on the design line only), the model-based controllers are designed on the design line,
  and the feed-forward is the design line's. `step` is the paper's Test Case 2 on the design line,
  for reference; each mismatch case (conf/case/mismatch_*.yaml) simulates a line whose web
  stiffness EA, bearing friction f_b or roller inertia J is off (per_roller: friction and inertia
  off in opposite directions on neighbouring rollers, the web 30 % stiffer), on the step reference;
  load_disturbance brakes roller 2 by 0.5 N m from t = 1 s on the nominal 30 N reference.
runs:
  - {name: step, command: 'r2r eval case=step "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_ea_low, command: 'r2r eval case=mismatch_ea_low "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_ea_high, command: 'r2r eval case=mismatch_ea_high "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_fb_low, command: 'r2r eval case=mismatch_fb_low "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_fb_high, command: 'r2r eval case=mismatch_fb_high "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_j_low, command: 'r2r eval case=mismatch_j_low "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_j_high, command: 'r2r eval case=mismatch_j_high "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: mismatch_per_roller, command: 'r2r eval case=mismatch_per_roller "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
  - {name: load_disturbance, command: 'r2r eval case=load_disturbance "controllers=[lqr,mpc,pi,sac,feedforward]" checkpoint=zoo:three_phase_s43 figures=false'}
tables:
  - kind: across_runs
    runs: &cases [step, mismatch_ea_low, mismatch_ea_high, mismatch_fb_low, mismatch_fb_high, mismatch_j_low,
                  mismatch_j_high, mismatch_per_roller, load_disturbance]
    columns: controllers
    controllers: &ctrls [lqr, mpc, pi, sac, feedforward]
    metrics: [tension_mae]
    title: "Tension MAE over every section (N)"
  - kind: across_runs
    runs: *cases
    columns: controllers
    controllers: *ctrls
    metrics: [tension_mae_s2]
    title: "Section-2 tension MAE (N)"
  - kind: across_runs
    runs: *cases
    columns: controllers
    controllers: *ctrls
    metrics: [steady_state_error_s2]
    title: "Section-2 steady-state error (N, the episode's last part)"
