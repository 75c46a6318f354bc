# residual_sac (conf/algo/residual_sac.yaml) on fresh seeds: one `r2r train` per seed, scored on
# both test cases at the end, summarised over the seeds (IQM and mean, rliable intervals) beside
# the baselines scored on the same episodes.
# The lead fills the seeds: edit the list below (every entry with {seed} is repeated per seed;
# quote such entries: YAML reads a bare {...} as a mapping).
seeds: [101, 102]
title: "residual_sac on fresh seeds: three-phase curriculum, 500k steps per seed"
description: >
  Each seed is one lockstep job of the residual_sac learner (the fast SAC with the aids that make
  it learn this line, docs/sac_diagnosis.md) at the paper's budget of 500k env steps; its best
  model (by the evaluation reward during training, as the paper selects) is scored on both test
  cases, 10 episodes each. The baselines are scored by the same harness on the same episodes.
runs:
  - name: "s{seed}"
    command: OMP_NUM_THREADS=1 r2r train algo=residual_sac curriculum=three_phase seed={seed} algo.total_timesteps=500000
    done: ["three_phase_s{seed}/final_scores.json"]
  - name: baselines_nominal
    command: r2r eval case=nominal "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_step
    command: r2r eval case=step "controllers=[lqr,mpc,pi,feedforward]" figures=false
tables:
  - kind: seeds
    runs: ["s{seed}"]
    baselines: [baselines_nominal, baselines_step]
    metrics: [nominal:tension_mae, nominal:tension_rmse, nominal:episode_reward, step:step_mae, step:rise_time,
              step:settling_time]
    title: "residual_sac over seeds, best models, 10 episodes per case"
