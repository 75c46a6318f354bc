# Model mismatch: the simulated line has EA 30 % above the line the controllers and the feed-forward
# are designed for; the paper's step reference (Test Case 2).
defaults:
  - step
  - _self_

name: mismatch_ea_high
description: "Step case on a line with EA 30 % above the design line"
line:
  scale: {E: 1.3}
paper: null
