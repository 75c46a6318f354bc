# The default learner (algo=apg) trained for the line MAE: a labelled variant, not the default
# (docs/apg.md, ninth and tenth rounds; its fresh-seed studies: conf/experiment/
# apg_line_mae_fresh_seeds.yaml and apg_line_mae_avg_fresh_seeds.yaml).
# Its objective adds to the paper's reward an absolute tension term, 1e4 times the squared one at a
# 1 N error, beyond a deadband of 0.01 N, the stepped sections weighing 1.05 times (the
# absolute-error MPC's cost, tools/abs_mpc.py). Episodes are weighed by 1 / (shortfall + c), c
# moving geometrically from 3000 at the first iteration to 1e6 at the last: those with a reference
# step lead (as in the plain return) while those without keep some tenth of their weight at first;
# the step size stays 1e-2 throughout, and backtracking keeps the steps that would lose the nominal
# point from being taken. The deployed actor is the Polyak average 0.9 avg + 0.1 iterate of the
# iterates (it is what is evaluated, selected and saved), so the constant step size's jitter at the
# nominal point is averaged out. The best model is selected on that same objective (with the last c). It
# starts from the feed-forward as apg does. On 4 development seeds (7, 8, 206130, 87156): section 2
# and the line MAE at or below the tuned LQR on all 8 mismatch and disturbance cases, the nominal
# reward 4.950-4.973 (the LQR's 4.98867).
# On 10 fresh seeds (apg_line_mae_avg_fresh_seeds): section 2 below the LQR on all 8 cases on every
# seed; the line MAE at or below it on every case on 8 of 10 seeds, its mismatch_ea_high interval
# reaching the LQR's; the nominal reward below the LQR's (IQM 4.965). Without the averaging
# (algo.polyak=0, apg_line_mae_fresh_seeds, 10 other seeds) the last models' intervals were below
# the LQR on every case and the selected models missed mismatch_ea_high.
# algo.polyak=0 algo.log_cost_offset_final=null algo.final_learning_rate=0.001 is its earlier form
# (c = 3000 throughout, the cosine step size): the line MAE on 6-8 of the 8 cases.
#   r2r train algo=apg_line_mae seed=43
defaults:
  - apg
  - _self_

label: apg_line_mae
objective: log_cost
log_cost_offset: 3000.0
log_cost_offset_final: 1000000.0
final_learning_rate: 0.01
polyak: 0.9
backtracking: 4
tension_abs_weight: 10000.0
tension_abs_deadband: 0.01
tension_abs_step_weight: 1.05
select_on: training
