# Model mismatch that differs per roller (N = 3 lines; for other N give N factors): friction and
# inertia off in opposite directions on neighbouring rollers, the web 30 % stiffer; step reference.
defaults:
  - step
  - _self_

name: mismatch_per_roller
description: "Step case, f_b x [1.3, 0.7, 1.3], J x [0.8, 1.2, 0.8], E x 1.3"
line:
  scale: {E: 1.3, f_b: [1.3, 0.7, 1.3], J: [0.8, 1.2, 0.8]}
paper: null
