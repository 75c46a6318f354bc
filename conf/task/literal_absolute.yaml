# The paper's literal action reading: torque = a * u_scale. With u_scale = 2 N m it cannot hold
# the nominal point (friction alone needs 2.53 N m, the last roller ~3.73 N m); kept to show it.
defaults:
  - paper
  - _self_

action_mode: absolute
