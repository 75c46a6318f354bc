# LQR designed on the model augmented with the env's EMA filter state a~_{t-1} (the rest as lqr).
# Tuned with `r2r tune controller=lqr_ema` (nominal, 3 episodes, max mean episode reward 4.9881).
defaults:
  - lqr
  - _self_

q_velocity: 0.0
augment_ema: true
