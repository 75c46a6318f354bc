# Credit assignment of the multi-agent learners: each roller's reward (1 - local_ratio) r_line +
# local_ratio r_i, from the line's reward alone to the roller's own span and drive alone.
#   r2r ablate ablation=local_ratio
#   r2r ablate ablation=local_ratio algo=mappo      # the same over another multi-agent learner
name: local_ratio
description: "Credit assignment: each roller's reward from the line's (local_ratio 0) to its own share (1)"
base: [algo=isac, curriculum=three_phase]
seeds: [42, 43, 44, 45, 46]
variants:
  line: [algo.local_ratio=0.0]
  mixed: [algo.local_ratio=0.5]
  own: [algo.local_ratio=1.0]
