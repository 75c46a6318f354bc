# The paper's MDP (Sec. 2.3 and 3): residual action around the feed-forward torque (see
# docs/modelling.md for why the literal absolute reading cannot hold the nominal point). Every
# value is the default of r2r_toolkit.task.TaskSpec / RewardSpec (stated there once, with units):
# 500 steps, u_scale 2 N m, EMA beta 0.7, noise std 0.05 on the torque, observation scaling
# (T - 30) / 40 N and (v - 0.01) / 0.02 m/s, Eq. 4 weights w_T 100, w_v 1000, w_c 0.1, w_s 0.5,
# w_viol 100, w_succ 1, scale 0.01, tension bounds [10, 50] N.
defaults:
  - base_task
  - _self_
