# rsl-rl PPO on the batched torch line (r2r_toolkit.training.ppo). Its values are the defaults of
# PPOOptions (r2r_toolkit/config/algos.py, stated there once with units and the measurements
# behind them); every one is an override:
#   r2r train algo=ppo algo.num_envs=4096 algo.device=cuda algo.view=per_roller
# Env steps of a run = max_iterations * num_steps_per_env * num_envs (line steps; the
# per-roller view has N agents per line). The paper trains SAC for 500k steps on one line.
defaults:
  - base_ppo
  - _self_

_target_: r2r_toolkit.training.learners.RslRlPPO   # the learner (validate + train)
name: ppo
label: ppo
