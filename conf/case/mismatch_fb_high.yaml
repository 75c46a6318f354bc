# Model mismatch: the simulated line has bearing friction f_b 30 % above the line the controllers and the feed-forward
# are designed for; the paper's step reference (Test Case 2).
defaults:
  - step
  - _self_

name: mismatch_fb_high
description: "Step case on a line with bearing friction f_b 30 % above the design line"
line:
  scale: {f_b: 1.3}
paper: null
