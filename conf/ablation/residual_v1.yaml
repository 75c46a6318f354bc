# The first leave-one-out (docs/sac_diagnosis.md): residual_sac as it was then, with a narrow
# start (alpha_0 0.01, initial std 0.135), against itself with one aid reverted to the paper's
# choice. Its sb3_entropy_start variant measured best, so residual_sac now starts as SB3 does;
# ablation=residual is the leave-one-out of the current residual_sac.
#   r2r ablate ablation=residual_v1 algo.total_timesteps=50000
name: residual_v1
description: "residual_sac with a narrow start (alpha_0 0.01, std 0.135), and with one aid reverted to the paper's choice"
base: [algo=residual_sac, curriculum=three_phase, algo.init_ent_coef=0.01, algo.init_log_std=-2.0]
seeds: [42, 43, 44]
variants:
  residual_sac: []
  no_anchor: [algo.anchor=off]
  paper_obs_scaling: [algo.obs_transform.tension_error=null, algo.obs_transform.velocity_error=null]
  raw_reward: [algo.reward_transform=linear, algo.reward_scale=1.0]
  uniform_warmup: [algo.warmup=uniform]
  sb3_entropy_start: [algo.init_ent_coef=1.0, algo.init_log_std=0.0]
