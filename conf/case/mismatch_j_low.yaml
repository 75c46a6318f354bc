# Model mismatch: the simulated line has roller inertia J 20 % below the line the controllers and the feed-forward
# are designed for; the paper's step reference (Test Case 2).
defaults:
  - step
  - _self_

name: mismatch_j_low
description: "Step case on a line with roller inertia J 20 % below the design line"
line:
  scale: {J: 0.8}
paper: null
