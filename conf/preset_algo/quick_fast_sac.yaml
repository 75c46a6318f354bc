# @package _global_
# preset=quick for algo=fast_sac: the replay-buffer learners' budget (quick_sac.yaml).
defaults:
  - quick_sac
