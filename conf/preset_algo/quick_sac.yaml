# @package _global_
# preset=quick for the replay-buffer learners (SB3 SAC, the fast SAC and its variants, the multi-agent
# learners): a few thousand steps with small networks.
algo:
  total_timesteps: 3000
  learning_starts: 500
  net_arch: [32, 32]
  batch_size: 64
  buffer_size: 10000
