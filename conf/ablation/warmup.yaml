# Warm-up actions before the first update: Gaussian residuals (std 0.1) around the feed-forward
# (residual_sac) against SB3's uniform actions in [-1, 1]^N (+-2 N m, the paper's).
name: warmup
description: "Warm-up: Gaussian residuals std 0.1 (residual_sac) vs uniform in [-1, 1]^N (the paper's)"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  gaussian: []
  uniform: [algo.warmup=uniform]
