# Discrete LQR on the Euler linearisation at the reference in force (see r2r_toolkit/controllers/lqr.py).
# Weights on the scaled deviations (T - T_ref)/40 N and (v - v_ref)/0.02 m/s and on the residual.
# Tuned with `r2r tune controller=lqr` (nominal, 3 episodes, max mean episode reward 4.9884).
_target_: r2r_toolkit.controllers.lqr.LQRController
_partial_: true
q_tension: 10000.0
q_velocity: 1.0
r: 0.1
augment_ema: false
integral: false
q_integral: 0.0
q_filter: 0.0
design_point: reference   # reference (linearise at the reference in force) | nominal (at design_tension, design_v0)
design_tension: 30.0      # N, the nominal design point
design_v0: 0.01           # m/s
