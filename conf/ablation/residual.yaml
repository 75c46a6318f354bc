# Leave one out: residual_sac against itself with one of its aids reverted to the paper's choice,
# same curriculum, seeds and budget (docs/sac_diagnosis.md). The single-factor ablations
# (normalisation, reward, warmup, entropy) are the same comparisons one at a time.
#   r2r ablate ablation=residual algo.total_timesteps=50000
name: residual
description: "residual_sac, and residual_sac with one aid reverted to the paper's choice"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  residual_sac: []
  no_anchor: [algo.anchor=off]
  paper_obs_scaling: [algo.obs_transform.tension_error=null, algo.obs_transform.velocity_error=null]
  raw_reward: [algo.reward_transform=linear, algo.reward_scale=1.0]
  uniform_warmup: [algo.warmup=uniform]
  narrow_start: [algo.init_ent_coef=0.01, algo.init_log_std=-2.0]
