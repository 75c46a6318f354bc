# Model mismatch: the simulated web is 30 % less stiff (E x 0.7, so EA 1680 N) than the line the
# controllers and the feed-forward are designed for; the paper's step reference (Test Case 2).
defaults:
  - step
  - _self_

name: mismatch_ea_low
description: "Step case on a line with EA 30 % below the design line"
line:
  scale: {E: 0.7}
paper: null
