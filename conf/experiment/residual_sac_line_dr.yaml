# The default learner (residual_sac, 100k env steps) trained on a randomised line
# (conf/curriculum/three_phase_line_dr.yaml: E, f_b and J per roller x U(0.65, 1.35) at every training
# episode, over the mismatch cases' ranges) on the same 10 fresh seeds as residual_sac_fresh_seeds, so
# the two studies compare seed for seed: does line randomisation make the learned controller robust to
# the line (at or below the LQR, designed on the design line, on every mismatch and disturbance case)?
# Each seed is one `r2r train`, its best and last models scored at the end beside LQR, MPC, PI and the
# feed-forward in the same evaluations (the same seeded episodes); IQM and mean over the seeds with
# rliable's 95 % stratified-bootstrap intervals.
#   R2R_RUNS=/data/r2r r2r reproduce residual_sac_line_dr --jobs 2
seeds: [87427, 218826, 258119, 464280, 527975, 563650, 606077, 653118, 869021, 885993]
title: "residual_sac on a randomised line, the same 10 fresh seeds: `r2r train algo=residual_sac curriculum=three_phase_line_dr`"
description: >
  The seeds of residual_sac_fresh_seeds (drawn at random after development; tuning seeds 7, 8, 10),
  each `r2r train algo=residual_sac seed=S curriculum=three_phase_line_dr` (residual_sac, 100k env steps; every training
  episode on a line whose E, f_b and J are drawn per roller from 0.65-1.35 of the design line's; the
  selection episodes on the design line), scored at the end: its best model and its last, beside the
  baselines, 10 episodes per case, the same seeded episodes for every controller. Rows `..., last model`
  are the last models. The baselines are designed on the design line (deterministic: one value each).
runs:
  - name: "s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=residual_sac seed={seed} curriculum=three_phase_line_dr progress_bar=false
      final_eval.baselines=[lqr,mpc,pi,feedforward]
      final_eval.cases=[nominal,step,mismatch_ea_low,mismatch_ea_high,mismatch_fb_low,mismatch_fb_high,mismatch_j_low,mismatch_j_high,mismatch_per_roller,load_disturbance]
    done: ["three_phase_line_dr_s{seed}/final_scores.json"]
  - name: baselines_nominal
    command: r2r eval case=nominal "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_step
    command: r2r eval case=step "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_ea_low
    command: r2r eval case=mismatch_ea_low "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_ea_high
    command: r2r eval case=mismatch_ea_high "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_fb_low
    command: r2r eval case=mismatch_fb_low "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_fb_high
    command: r2r eval case=mismatch_fb_high "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_j_low
    command: r2r eval case=mismatch_j_low "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_j_high
    command: r2r eval case=mismatch_j_high "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_per_roller
    command: r2r eval case=mismatch_per_roller "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_load_disturbance
    command: r2r eval case=load_disturbance "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: seed_times
    command: python tools/seed_times.py {run_dir}/..
    stdout: times.txt
tables:
  - kind: seeds
    runs: ["s{seed}"]
    baselines: [baselines_nominal, baselines_step]
    metrics: [nominal:tension_mae, nominal:episode_reward, step:step_mae, step:episode_reward, step:rise_time,
              step:settling_time]
    title: "The test cases: residual_sac trained on a randomised line, 10 fresh seeds, best and last models, 10 episodes per case"
  - kind: seeds
    runs: ["s{seed}"]
    baselines: [baselines_mismatch_ea_low, baselines_mismatch_ea_high, baselines_mismatch_fb_low, baselines_mismatch_fb_high, baselines_mismatch_j_low, baselines_mismatch_j_high, baselines_mismatch_per_roller, baselines_load_disturbance]
    metrics: [mismatch_ea_low:tension_mae_s2, mismatch_ea_low:tension_mae, mismatch_ea_high:tension_mae_s2, mismatch_ea_high:tension_mae, mismatch_fb_low:tension_mae_s2, mismatch_fb_low:tension_mae, mismatch_fb_high:tension_mae_s2, mismatch_fb_high:tension_mae, mismatch_j_low:tension_mae_s2, mismatch_j_low:tension_mae, mismatch_j_high:tension_mae_s2, mismatch_j_high:tension_mae, mismatch_per_roller:tension_mae_s2, mismatch_per_roller:tension_mae, load_disturbance:tension_mae_s2, load_disturbance:tension_mae]
    title: "Mismatch and disturbance cases (LQR designed on the design line): section-2 MAE and line MAE (N), the same runs"
  - kind: output
    runs: [seed_times]
    speed: true
    title: "Training wall time per seed (two seeds at a time on the 2 cores, one torch thread each)"
