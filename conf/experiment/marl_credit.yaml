# Credit assignment of the multi-agent learner (issue: an ablation over local_ratio, and shared
# against per-agent parameters), at a third of the budget (500k line steps) and three seeds for the
# 2-core time it takes; `r2r ablate ablation=local_ratio algo=mappo` / `ablation=sharing` run the same
# factors at the full budget and five seeds.
#   R2R_RUNS=/data/r2r r2r reproduce marl_credit --jobs 2
title: "Credit assignment: local_ratio and parameter sharing (mappo, 500k line steps, 3 seeds)"
description: >
  Each roller's reward is (1 - local_ratio) r_line + local_ratio r_i. `line`: local_ratio 0 (the
  line's reward, the default); `mixed`: 0.5; `own`: 1 (each roller its own span and drive);
  `per_agent`: local_ratio 0 with one network per roller instead of one shared. Seeds 73044, 246552,
  328112; the rest as `algo=mappo`.
runs:
  - name: "credit_line_s73044"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.0 algo.total_timesteps=500000 +ablation_variant=line
      seed=73044 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_line_s246552"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.0 algo.total_timesteps=500000 +ablation_variant=line
      seed=246552 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_line_s328112"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.0 algo.total_timesteps=500000 +ablation_variant=line
      seed=328112 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_mixed_s73044"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.5 algo.total_timesteps=500000 +ablation_variant=mixed
      seed=73044 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_mixed_s246552"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.5 algo.total_timesteps=500000 +ablation_variant=mixed
      seed=246552 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_mixed_s328112"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=0.5 algo.total_timesteps=500000 +ablation_variant=mixed
      seed=328112 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_own_s73044"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=1.0 algo.total_timesteps=500000 +ablation_variant=own
      seed=73044 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_own_s246552"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=1.0 algo.total_timesteps=500000 +ablation_variant=own
      seed=246552 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_own_s328112"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.local_ratio=1.0 algo.total_timesteps=500000 +ablation_variant=own
      seed=328112 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_per_agent_s73044"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.sharing=per_agent algo.total_timesteps=500000 +ablation_variant=per_agent
      seed=73044 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_per_agent_s246552"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.sharing=per_agent algo.total_timesteps=500000 +ablation_variant=per_agent
      seed=246552 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "credit_per_agent_s328112"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo algo.sharing=per_agent algo.total_timesteps=500000 +ablation_variant=per_agent
      seed=328112 progress_bar=false final_eval.baselines=[pi,lqr]
tables:
  - kind: seeds
    runs: [credit_line_s73044, credit_line_s246552, credit_line_s328112, credit_mixed_s73044, credit_mixed_s246552, credit_mixed_s328112, credit_own_s73044, credit_own_s246552, credit_own_s328112, credit_per_agent_s73044, credit_per_agent_s246552, credit_per_agent_s328112]
    metrics: [nominal:tension_mae, step:step_mae]
    title: "Credit assignment (mappo, 500k line steps, 3 seeds): local_ratio 0 (line), 0.5 (mixed), 1 (own share); per-agent parameters"
