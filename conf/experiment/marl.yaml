# The multi-agent learners on fresh seeds (docs/marl.md). Seeds 73044, 246552, 328112, 852065 and
# 909755 were drawn at random once development was done (python3 -c "import secrets; print(sorted(
# secrets.randbelow(10**6) for _ in range(5)))" on 2026-12-17; tuning seeds 7 and 8). Each seed is one
# `r2r train`, its best and last models scored at the end beside the decentralised PI, LQR, MPC and the
# feed-forward in the same evaluations; each trained policy is then scored unchanged on six_section and
# nonuniform_four beside PI and LQR designed for those lines. The line-mix and the credit-assignment
# runs use the first three seeds (the ablation at a third of the budget), for the 2-core time they take.
#   R2R_RUNS=/data/r2r r2r reproduce marl --jobs 2
seeds: [73044, 246552, 328112, 852065, 909755]
title: "Each roller an agent: MAPPO and MAPPO on the PI, 5 fresh seeds, any line length"
description: >
  Seeds 73044, 246552, 328112, 852065 and 909755, drawn at random after development (tuning seeds 7
  and 8). `mappo` is `r2r train algo=mappo seed=S` (1.5M line steps, 64 lines, the three-phase
  curriculum, selection on 20 fixed episodes of the final phase): one shared actor on each roller's 12
  local features, a centralised value, the residual on the feed-forward as the paper's. `mappo_pi` is the
  labelled variant `algo=mappo_pi`: the same learner adding its residual to each roller's decentralised
  PI loop. Both execute decentralised: every roller acts on its own measurements. Scored at the end,
  10 episodes per case, the same seeded episodes for every controller; rows `..., last model` are the
  last models.
runs:
  - name: "mappo_s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo seed={seed} progress_bar=false
      final_eval.baselines=[pi,lqr,mpc,feedforward]
  - name: "mappo_pi_s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo_pi seed={seed} progress_bar=false
      final_eval.baselines=[pi,lqr,mpc,feedforward]
  - name: baselines_nominal
    command: r2r eval case=nominal "controllers=[pi,lqr,mpc,feedforward]" figures=false
  - name: baselines_step
    command: r2r eval case=step "controllers=[pi,lqr,mpc,feedforward]" figures=false
  - name: throughput
    command: python benchmarks/marl_throughput.py --train-steps 20000
    stdout: throughput.txt
tables:
  - kind: seeds
    runs: ["mappo_s{seed}", "mappo_pi_s{seed}"]
    baselines: [baselines_nominal, baselines_step]
    metrics: [nominal:tension_mae, nominal:episode_reward, step:step_mae, step:episode_reward, step:rise_time]
    title: "The test cases on the three-section line: 5 fresh seeds, best and last models, 10 episodes per case"
  - kind: output
    runs: [throughput]
    speed: true
    title: "Throughput: the PettingZoo path against the batched line, and whole training runs"
