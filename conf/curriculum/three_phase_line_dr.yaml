# The paper's three phases on a randomised line: at every training episode the simulated line's
# Young's modulus (line-wide: one material), bearing friction and inertia (per roller) are drawn
# uniformly around the design line's, over more than the mismatch cases' ranges (E, f_b x 0.7-1.3,
# J x 0.8-1.2). Observations, reward and feed-forward keep the design line; the selection episodes
# run on the design line. Fast SAC learners (algo=fast_sac, residual_sac) and apg; apg's exact
# gradient needs backtracking on randomised lines (docs/apg.md, "Line randomisation"):
#   r2r train curriculum=three_phase_line_dr seed=43 algo.backtracking=4
defaults:
  - three_phase
  - _self_

name: three_phase_line_dr
description: "Paper's three phases; E, f_b and J (per roller) x U(0.65, 1.35) at every training episode"
line_randomization:
  E: [0.65, 1.35]
  f_b: [0.65, 1.35]
  J: [0.65, 1.35]
