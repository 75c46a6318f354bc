# The default learner (algo=apg) trained for the line MAE: a labelled variant, not the default, and
# not a result on fresh seeds (docs/apg.md, "The line-MAE variant (ninth round)").
# Its objective adds to the paper's reward an absolute tension term, 1e4 times the squared one at a
# 1 N error, beyond a deadband of 0.01 N, the stepped sections weighing 1.05 times (the
# absolute-error MPC's cost, tools/abs_mpc.py). Episodes are weighed by 1 / (shortfall + 3000), so
# those with a reference step lead (as in the plain return) while those without keep some tenth of
# their weight; backtracking keeps the steps that would lose the nominal point from being taken.
# The best model is selected on that same objective. It starts from the feed-forward as apg does.
# On 4 development seeds: section 2 at or below the tuned LQR on all 8 mismatch and disturbance
# cases, the line MAE on 6-8 of them, the nominal reward 4.970-4.975 (the LQR's 4.98867).
# algo.objective=return algo.backtracking=0 is its first form: the line MAE on all 8 cases on seeds
# 7 and 8, and a collapse on a fresh seed.
#   r2r train algo=apg_line_mae seed=43
defaults:
  - apg
  - _self_

label: apg_line_mae
objective: log_cost
log_cost_offset: 3000.0
backtracking: 4
tension_abs_weight: 10000.0
tension_abs_deadband: 0.01
tension_abs_step_weight: 1.05
select_on: training
