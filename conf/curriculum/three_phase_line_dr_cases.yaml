# The paper's three phases on a line randomised over the mismatch cases' own ranges: at every
# training episode E (line-wide) and f_b (per roller) x U(0.7, 1.3), J (per roller) x U(0.8, 1.2),
# which hold every mismatch case's line (conf/case/mismatch_*.yaml). Otherwise as
# three_phase_line_dr (observations, reward, feed-forward and selection keep the design line).
# apg needs backtracking for its exact gradient on randomised lines (docs/apg.md, "Line randomisation"):
#   r2r train curriculum=three_phase_line_dr_cases algo.backtracking=4 seed=43
defaults:
  - three_phase_line_dr
  - _self_

name: three_phase_line_dr_cases
description: "Paper's three phases; E and f_b (per roller) x U(0.7, 1.3), J (per roller) x U(0.8, 1.2) at every training episode"
line_randomization:
  E: [0.7, 1.3]
  f_b: [0.7, 1.3]
  J: [0.8, 1.2]
