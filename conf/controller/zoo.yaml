# A policy of the zoo (r2r_toolkit/zoo/policies/, listed by `r2r zoo`), run as a numpy actor:
#   r2r eval case=nominal controller=zoo                      # zoo:residual_sac_median: the median of the 10 fresh seeds
#   r2r eval case=nominal controller=zoo controller.checkpoint=zoo:three_phase_s43   # a picked snapshot, kept for reference
#   r2r eval case=step controller=zoo controller.checkpoint=zoo:paper_three_phase_s43
#   r2r eval case=nominal "controllers=[lqr,mpc,pi,zoo]"
_target_: r2r_toolkit.controllers.learned.NumpyPolicyController
_partial_: true
checkpoint: zoo:residual_sac_median
