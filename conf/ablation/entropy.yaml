# The temperature and the policy's initial spread: alpha_0 = 0.01 and std_0 = 0.135 (residual_sac)
# against SB3's alpha_0 = 1 and std_0 = 1; and the entropy target -N against -3N.
name: entropy
description: "Entropy: alpha_0 0.01, std_0 0.135 (residual_sac) vs SB3's alpha_0 1, std_0 1; target -N vs -3N"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  residual: []
  sb3_start: [algo.init_ent_coef=1.0, algo.init_log_std=0.0]
  target_3n: [algo.target_entropy=-9.0]
