# The shared per-roller policies of `r2r reproduce marl` and `r2r reproduce marl_mix`, scored unchanged
# on lines they were not trained on (six_section; nonuniform_four: four spans of different lengths),
# beside PI and LQR designed for those lines. Run after those two manifests (it reads their folders).
#   R2R_RUNS=/data/r2r r2r reproduce marl_lines --jobs 2
seeds: [73044, 246552, 328112, 852065, 909755]
title: "Any line length: the three-section policies on six_section and nonuniform_four, unchanged"
description: >
  Each policy of the `marl` section (and of the line mix) is scored without retraining on another
  line; PI and LQR are designed for that line. `marl` is the run's best model, `marl_last` its last;
  10 episodes per case, the same seeded episodes for every controller (the values are means over them).
runs:
  - name: "mappo_s{seed}_six_section_nominal"
    command: r2r eval plant=six_section case=nominal "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_s{seed} figures=false
    label: "mappo s{seed}"
  - name: "mappo_s{seed}_six_section_step"
    command: r2r eval plant=six_section case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_s{seed} figures=false
    label: "mappo s{seed}"
  - name: "mappo_s{seed}_nonuniform_four_nominal"
    command: r2r eval plant=nonuniform_four case=nominal "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_s{seed} figures=false
    label: "mappo s{seed}"
  - name: "mappo_s{seed}_nonuniform_four_step"
    command: r2r eval plant=nonuniform_four case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_s{seed} figures=false
    label: "mappo s{seed}"
  - name: "mappo_pi_s{seed}_six_section_nominal"
    command: r2r eval plant=six_section case=nominal "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_pi_s{seed} figures=false
    label: "mappo_pi s{seed}"
  - name: "mappo_pi_s{seed}_six_section_step"
    command: r2r eval plant=six_section case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_pi_s{seed} figures=false
    label: "mappo_pi s{seed}"
  - name: "mappo_pi_s{seed}_nonuniform_four_nominal"
    command: r2r eval plant=nonuniform_four case=nominal "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_pi_s{seed} figures=false
    label: "mappo_pi s{seed}"
  - name: "mappo_pi_s{seed}_nonuniform_four_step"
    command: r2r eval plant=nonuniform_four case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl/mappo_pi_s{seed} figures=false
    label: "mappo_pi s{seed}"
  - name: "mix_s73044_six_section_step"
    command: r2r eval plant=six_section case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl_mix/mix_s73044 figures=false
    label: "ippo_pi_mix s73044"
  - name: "mix_s246552_six_section_step"
    command: r2r eval plant=six_section case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl_mix/mix_s246552 figures=false
    label: "ippo_pi_mix s246552"
  - name: "mix_s328112_six_section_step"
    command: r2r eval plant=six_section case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint={runs}/marl_mix/mix_s328112 figures=false
    label: "ippo_pi_mix s328112"
tables:
  - kind: across_runs
    runs: ["mappo_s{seed}_six_section_nominal"]
    columns: controllers
    metrics: [tension_mae]
    title: "mappo trained on three_section, scored unchanged on six_section, nominal case: tension_mae (N); PI and LQR designed for six_section"
  - kind: across_runs
    runs: ["mappo_s{seed}_six_section_step"]
    columns: controllers
    metrics: [step_mae]
    title: "mappo trained on three_section, scored unchanged on six_section, step case: step_mae (N); PI and LQR designed for six_section"
  - kind: across_runs
    runs: ["mappo_s{seed}_nonuniform_four_nominal"]
    columns: controllers
    metrics: [tension_mae]
    title: "mappo trained on three_section, scored unchanged on nonuniform_four, nominal case: tension_mae (N); PI and LQR designed for nonuniform_four"
  - kind: across_runs
    runs: ["mappo_s{seed}_nonuniform_four_step"]
    columns: controllers
    metrics: [step_mae]
    title: "mappo trained on three_section, scored unchanged on nonuniform_four, step case: step_mae (N); PI and LQR designed for nonuniform_four"
  - kind: across_runs
    runs: ["mappo_pi_s{seed}_six_section_nominal"]
    columns: controllers
    metrics: [tension_mae]
    title: "mappo_pi trained on three_section, scored unchanged on six_section, nominal case: tension_mae (N); PI and LQR designed for six_section"
  - kind: across_runs
    runs: ["mappo_pi_s{seed}_six_section_step"]
    columns: controllers
    metrics: [step_mae]
    title: "mappo_pi trained on three_section, scored unchanged on six_section, step case: step_mae (N); PI and LQR designed for six_section"
  - kind: across_runs
    runs: ["mappo_pi_s{seed}_nonuniform_four_nominal"]
    columns: controllers
    metrics: [tension_mae]
    title: "mappo_pi trained on three_section, scored unchanged on nonuniform_four, nominal case: tension_mae (N); PI and LQR designed for nonuniform_four"
  - kind: across_runs
    runs: ["mappo_pi_s{seed}_nonuniform_four_step"]
    columns: controllers
    metrics: [step_mae]
    title: "mappo_pi trained on three_section, scored unchanged on nonuniform_four, step case: step_mae (N); PI and LQR designed for nonuniform_four"
  - kind: across_runs
    runs: [mix_s73044_six_section_step, mix_s246552_six_section_step, mix_s328112_six_section_step]
    columns: controllers
    metrics: [step_mae]
    title: "The line-mix policies on six_section, step case: step_mae (N)"
