# The MPC with preview: the known reference schedule (the recipe) over its 10-step horizon; the
# rest as mpc.
defaults:
  - mpc
  - _self_

preview: true
