# The paper's SAC (algo=fast_sac: SB3's update step for step, 3 x 256 ELU nets) against the learner
# that learns this line (algo=residual_sac), same curriculum, seeds and budget.
#   r2r ablate ablation=learner algo.total_timesteps=100000
name: learner
description: "Learner: the paper's SAC recipe vs residual_sac (same update, the learner's own aids)"
base: [curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  residual_sac: [algo=residual_sac]
  paper_sac: [algo=fast_sac]
