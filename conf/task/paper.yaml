# The paper's MDP (Sec. 2.3 and 3): residual action around the feed-forward torque (see
# docs/modelling.md for why the literal absolute reading cannot hold the nominal point).
defaults:
  - base_task
  - _self_

max_steps: 500          # 5 s at dt = 0.01 s; the limit is truncation
action_mode: residual   # residual | absolute
u_scale: 2.0            # N m per unit action
ema_beta: 0.7
noise_std: 0.05         # on the normalised action
noise_on: torque        # torque (after the EMA) | action (before it)
T_nominal: 30.0
T_range: 40.0
v_nominal: 0.01
v_range: 0.02
reward:
  w_T: 100.0
  w_v: 1000.0
  w_c: 0.1
  w_s: 0.5
  w_viol: 100.0
  w_succ: 1.0
  scale: 0.01
  tension_bounds: [10.0, 50.0]
  success_tension: 0.5
  success_velocity: 0.001
  effort_signal: smoothed
  violation: hinge
