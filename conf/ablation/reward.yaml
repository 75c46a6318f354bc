# What the critic regresses on: symlog(10 r) (residual_sac) against the task's reward as it is
# (the paper's). The task's reward, the evaluation returns and every metric are the same.
name: reward
description: "Critic target: symlog(10 r) (residual_sac) vs the raw reward r (the paper's)"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  symlog: []
  raw: [algo.reward_transform=linear, algo.reward_scale=1.0]
