# Decentralised PI: roller i regulates span i (upstream), clamping anti-windup.
# Tuned defaults: see docs/evaluation.md, "Tuning" (r2r tune controller=pi).
_target_: r2r_toolkit.controllers.pi.PIController
_partial_: true
kp: 100.0
ki: 300.0
kv: 30.0
anti_windup: clamping
