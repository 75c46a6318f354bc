# An unmeasured load torque: roller 2 braked by 0.5 N m from t = 1 s to the end (a quarter of the
# actuator's u_scale), on the nominal 30 N reference. No reference step: the error it leaves is
# the case's score (tension MAE, per-section steady-state error).
defaults:
  - nominal
  - _self_

name: load_disturbance
description: "Nominal reference, roller 2 braked by an unmeasured 0.5 N m from t = 1 s"
disturbance:
  - {roller: 2, torque: -0.5, time: 1.0, duration: null}
paper: null
