# A policy of the zoo (r2r_toolkit/zoo/policies/, listed by `r2r zoo`), run as a numpy actor:
#   r2r eval case=nominal controller=zoo                      # zoo:apg_select_median: the default learner's median of its 10 fresh seeds
#   r2r eval case=nominal controller=zoo controller.checkpoint=zoo:apg_linear_median  # the second study's median (linear path in 1 N units)
#   r2r eval case=nominal controller=zoo controller.checkpoint=zoo:residual_sac_median  # the model-free residual_sac's median seed
#   r2r eval case=nominal controller=zoo controller.checkpoint=zoo:three_phase_s43   # a picked snapshot, kept for reference
#   r2r eval case=step controller=zoo controller.checkpoint=zoo:paper_three_phase_s43
#   r2r eval case=nominal "controllers=[lqr,mpc,pi,zoo]"
_target_: r2r_toolkit.controllers.learned.NumpyPolicyController
_partial_: true
checkpoint: zoo:apg_select_median
