# The paper's Table 4 (Sec. 4.5): the training strategy, every curriculum x seed.
#   r2r ablate                              # SB3 SAC, the paper's budget
#   r2r ablate algo=fast_sac                # the same runs with the fast SAC (algo.lockstep=true: in one process)
#   r2r ablate algo=residual_sac            # the curricula with the learner that works
#   r2r ablate algo=ppo                     # rsl-rl PPO: one run per job, scored and tabled like the others
name: curriculum
description: "Training strategy (paper Table 4): three-phase curriculum vs domain randomisation vs vanilla"
base: [algo=sac]        # the paper's recipe (overrides applied to every variant; algo=... on the command line wins)
seeds: [42, 43, 44]
variants:                # variant name -> the overrides that make it
  three_phase: [curriculum=three_phase]
  domain_randomization: [curriculum=domain_randomization]
  vanilla: [curriculum=vanilla]
