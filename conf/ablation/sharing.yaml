# One network for every roller (runs on a line of any length) against one per roller.
#   r2r ablate ablation=sharing
name: sharing
description: "Parameters: one network shared by every roller vs one per roller"
base: [algo=isac, curriculum=three_phase]
seeds: [42, 43, 44, 45, 46]
variants:
  shared: [algo.sharing=shared]
  per_agent: [algo.sharing=per_agent]
