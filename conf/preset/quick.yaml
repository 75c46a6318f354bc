# @package _global_
# A pipeline check: the whole pipeline end to end in minutes (CI runs it). The learner's own small
# budget comes from conf/preset_algo/quick_<algo>.yaml (composed after this file, so every learner
# has one). Numbers from this preset show the pipeline works; they are not a reproduction.
preset_label: quick
eval:
  freq: 1000
  n_episodes: 2
checkpoint:
  freq: 1000
final_eval:
  n_episodes: 3
progress_bar: false
verbose: 0
