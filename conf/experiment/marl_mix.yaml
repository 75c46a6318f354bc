# Training on a mix of line lengths: MAPPO on the PI with a local critic (IPPO on the PI), 64
# three-section and 64 six-section lines per step, shared actor; the first three fresh seeds of `marl`.
#   R2R_RUNS=/data/r2r r2r reproduce marl_mix --jobs 2
title: "Trained on a mix of line lengths"
description: >
  `algo=mappo_pi algo.critic=local "algo.plants=[three_section,six_section]"`: one shared actor
  learns from both line lengths at once (a centralised value needs one line length, so the critic is
  local); 1.5M line steps of both lengths together; selection on the three-section line's episodes;
  seeds 73044, 246552, 328112. Its six-section scores are in the next section's tables.
runs:
  - name: "mix_s73044"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo_pi algo.critic=local "algo.plants=[three_section,six_section]"
      algo.label=ippo_pi_mix seed=73044 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "mix_s246552"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo_pi algo.critic=local "algo.plants=[three_section,six_section]"
      algo.label=ippo_pi_mix seed=246552 progress_bar=false final_eval.baselines=[pi,lqr]
  - name: "mix_s328112"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=mappo_pi algo.critic=local "algo.plants=[three_section,six_section]"
      algo.label=ippo_pi_mix seed=328112 progress_bar=false final_eval.baselines=[pi,lqr]
tables:
  - kind: seeds
    runs: [mix_s73044, mix_s246552, mix_s328112]
    metrics: [nominal:tension_mae, step:step_mae]
    title: "Trained on a mix of line lengths (three_section and six_section lines, local critic), scored on three_section"
