# @package _global_
# preset=quick for algo=mappo_pi: the replay-buffer learners' budget (quick_sac.yaml).
defaults:
  - quick_sac
