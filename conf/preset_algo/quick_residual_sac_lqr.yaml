# @package _global_
# preset=quick for algo=residual_sac_lqr: the replay-buffer learners' budget (quick_sac.yaml).
defaults:
  - quick_sac
