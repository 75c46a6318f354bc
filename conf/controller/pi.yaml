# Decentralised PI: roller i regulates span i (upstream), clamping anti-windup.
# Tuned with `r2r tune controller=pi` (nominal, 3 episodes, max mean episode reward 4.9791).
_target_: r2r_toolkit.controllers.pi.PIController
_partial_: true
kp: 100.0
ki: 30.0
kv: 10.0
anti_windup: clamping
