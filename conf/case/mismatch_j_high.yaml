# Model mismatch: the simulated line has roller inertia J 20 % above the line the controllers and the feed-forward
# are designed for; the paper's step reference (Test Case 2).
defaults:
  - step
  - _self_

name: mismatch_j_high
description: "Step case on a line with roller inertia J 20 % above the design line"
line:
  scale: {J: 1.2}
paper: null
