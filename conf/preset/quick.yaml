# @package _global_
# A few thousand steps with small networks: the whole pipeline end to end in minutes (CI runs it).
# Numbers from this preset show the pipeline works; they are not a reproduction.
preset_label: quick
algo:
  total_timesteps: 3000
  learning_starts: 500
  net_arch: [32, 32]
  batch_size: 64
  buffer_size: 10000
eval:
  freq: 1000
  n_episodes: 2
checkpoint:
  freq: 1000
final_eval:
  n_episodes: 3
progress_bar: false
verbose: 0
