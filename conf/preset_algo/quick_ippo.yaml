# @package _global_
# preset=quick for algo=ippo: the replay-buffer learners' budget (quick_sac.yaml).
defaults:
  - quick_sac
