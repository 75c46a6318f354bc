# Where the LQR and the MPC are linearised: at the reference in force (the default) or at 30 N.
title: "Design point: linearised at the reference in force vs at 30 N"
description: >
  10 episodes each. EA = 2400 N is large against these tensions, so the Jacobian moves little with
  the operating point and so do the scores; the default is the reference because it is the right
  linearisation, not because it wins here. The six-section case holds [28, 36, 20, 40, 24, 32] N
  and steps section 3 to 44 N at 0.5 s.
runs:
  - name: step_lqr_reference
    label: paper step, reference
    command: r2r eval case=step controller=lqr controller.design_point=reference figures=false
  - name: step_lqr_nominal
    label: paper step, nominal
    command: r2r eval case=step controller=lqr controller.design_point=nominal figures=false
  - name: step_mpc_reference
    label: paper step, reference
    command: r2r eval case=step controller=mpc controller.design_point=reference figures=false
  - name: step_mpc_nominal
    label: paper step, nominal
    command: r2r eval case=step controller=mpc controller.design_point=nominal figures=false
  - name: six_lqr_reference
    label: six sections, reference
    command: >-
      r2r eval plant=six_section case=step "case.reference.tension=[28,36,20,40,24,32]"
      "case.reference.steps=[{time:0.5,section:3,value:44.0}]" case.stepped_section=3
      controller=lqr controller.design_point=reference figures=false
  - name: six_lqr_nominal
    label: six sections, nominal
    command: >-
      r2r eval plant=six_section case=step "case.reference.tension=[28,36,20,40,24,32]"
      "case.reference.steps=[{time:0.5,section:3,value:44.0}]" case.stepped_section=3
      controller=lqr controller.design_point=nominal figures=false
  - name: six_mpc_reference
    label: six sections, reference
    command: >-
      r2r eval plant=six_section case=step "case.reference.tension=[28,36,20,40,24,32]"
      "case.reference.steps=[{time:0.5,section:3,value:44.0}]" case.stepped_section=3
      controller=mpc controller.design_point=reference figures=false
  - name: six_mpc_nominal
    label: six sections, nominal
    command: >-
      r2r eval plant=six_section case=step "case.reference.tension=[28,36,20,40,24,32]"
      "case.reference.steps=[{time:0.5,section:3,value:44.0}]" case.stepped_section=3
      controller=mpc controller.design_point=nominal figures=false
tables:
  - kind: across_runs
    runs: [step_lqr_reference, step_lqr_nominal, step_mpc_reference, step_mpc_nominal,
           six_lqr_reference, six_lqr_nominal, six_mpc_reference, six_mpc_nominal]
    metrics: [tension_mae, step_mae, rise_time, settling_time, adjacent_max_deviation]
    title: "Case and design point (rows), the stepped section's metrics"
