# @package _global_
# preset=quick for algo=apg: 10 iterations of 16 episodes, 4 selection episodes.
algo:
  total_timesteps: 80000
  num_envs: 16
  eval_every: 2
  selection_episodes: 4
  checkpoint_every: 2
