# @package _global_
# preset=quick for algo=ppo: 3 iterations of 64 lines x 32 steps, 2 scoring episodes.
algo:
  num_envs: 64
  num_steps_per_env: 32
  max_iterations: 3
  save_interval: 1
  eval_episodes: 2
  eval_interval: 1
