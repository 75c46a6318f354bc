# LQR whose cost is the env's own reward (Eq. 4): its tension, velocity, effort and smoothness terms
# as exact LQ weights on the model augmented with the EMA filter state (cost: reward, see
# r2r_toolkit/controllers/lqr.py:reward_weights). Nothing is tuned: on the linearised line with its
# Gaussian torque noise this is the controller of highest expected reward (the basis of the
# nominal reward bound, docs/bounds.md).
defaults:
  - lqr
  - _self_

augment_ema: true
cost: reward
name: lqr_reward
