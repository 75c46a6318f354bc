# The default learner (algo=apg) trained for the line MAE: a labelled variant, not the default.
# Its objective is the mean return (objective: return, so the episodes with a reference step lead)
# of the paper's reward plus an absolute tension term, 1e4 times the squared one at a 1 N error,
# beyond a deadband of 0.01 N, the stepped sections weighing 1.05 times (the absolute-error MPC's
# cost, tools/abs_mpc.py); the best model is selected on that same objective. It starts from the
# feed-forward as apg does. On the mismatch and disturbance cases it beats the tuned LQR on section 2
# and on the line MAE; it fights the process noise at the nominal point with torque, which the
# paper's reward charges for (nominal reward below the LQR's). docs/apg.md, "The line-MAE variant".
#   r2r train algo=apg_line_mae seed=43
defaults:
  - apg
  - _self_

label: apg_line_mae
objective: return
tension_abs_weight: 10000.0
tension_abs_deadband: 0.01
tension_abs_step_weight: 1.05
select_on: training
