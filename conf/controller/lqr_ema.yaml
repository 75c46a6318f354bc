# LQR designed on the model augmented with the env's EMA filter state a~_{t-1}.
# Tuned with `r2r tune controller=lqr_ema` (nominal, 3 episodes, max mean episode reward 4.9881).
_target_: r2r_toolkit.controllers.lqr.LQRController
_partial_: true
q_tension: 10000.0
q_velocity: 0.0
r: 0.1
augment_ema: true
integral: false
q_integral: 0.0
q_filter: 0.0
design_point: reference   # reference (linearise at the reference in force) | nominal (at design_tension, design_v0)
design_tension: 30.0      # N, the nominal design point
design_v0: 0.01           # m/s
