# The temperature and the policy's initial spread: SB3's alpha_0 = 1 and std_0 = 1 (residual_sac)
# against a narrow start, alpha_0 = 0.01 and std_0 = 0.135; and the entropy target -N against -3N.
name: entropy
description: "Entropy: SB3's alpha_0 1, std_0 1 (residual_sac) vs a narrow alpha_0 0.01, std_0 0.135; target -N vs -3N"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  residual: []
  narrow_start: [algo.init_ent_coef=0.01, algo.init_log_std=-2.0]
  target_3n: [algo.target_entropy=-9.0]
