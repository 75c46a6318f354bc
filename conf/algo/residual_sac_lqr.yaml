# residual_sac as a residual on the tuned LQR (conf/controller/lqr.yaml, designed on the design line):
# a labelled variant (residual policy learning), not the paper's learner. The line receives
# clip(a_LQR(s) + a(s), -1, 1); the actor's output layer starts near zero (actor_out_gain 0.01) and
# is anchored, so the first evaluations score as the LQR. Values: residual_sac's; see
# r2r_toolkit/controllers/residual_base.py and docs/sac_diagnosis.md ("A residual on the LQR").
#   r2r train algo=residual_sac_lqr seed=43
defaults:
  - residual_sac
  - _self_

label: residual_sac_lqr
base: lqr
