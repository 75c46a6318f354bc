# The default learner with the reward's velocity weight multiplied 64 times in its training objective,
# `r2r train seed=S algo.velocity_weight_scale=64 algo.select_on=training` (docs/apg.md, eleventh
# round: m = 64 is where the reward-weighted LQR with that cost has its line MAE below the tuned
# LQR's on all 8 mismatch and disturbance cases with the nominal reward kept; checked on the
# development seeds 7 and 8), on fresh seeds drawn at random after that (python3 -c "import secrets;
# print(sorted(secrets.randbelow(10**6) for _ in range(10)))" on 2026-12-18 at 18:53 UTC; none of the
# earlier studies' or development seeds). Each seed is one such `r2r train`, its best model (selected
# on the shaped training objective over 20 fixed episodes of the final phase) and its last model scored
# at the end beside LQR, the reward-weighted LQR (lqr_reward), MPC, PI and the feed-forward in the same
# evaluations (the same seeded episodes), on both test cases and on every mismatch and disturbance
# case; the table is IQM and mean over the seeds with rliable's 95 % stratified-bootstrap intervals.
#   R2R_RUNS=/data/r2r r2r reproduce apg_velocity_fresh_seeds --jobs 2
seeds: [149429, 228928, 450434, 451188, 635252, 788332, 799649, 825569, 947397, 967633]
title: "The default learner with the velocity weight x64 on 10 fresh seeds: `r2r train seed=S algo.velocity_weight_scale=64 algo.select_on=training`, 3.2M env steps (100 iterations) per seed"
description: >
  Seeds 149429, 228928, 450434, 451188, 635252, 788332, 799649, 825569, 947397 and 967633, drawn at
  random after development (development seeds: 7 and 8). Each seed is `r2r train seed=S
  algo.velocity_weight_scale=64 algo.select_on=training`: the default learner (apg) whose training
  rollouts weigh the reward's velocity term 64 times (the curve and every score stay the paper's
  reward), the best model the one of highest negated training objective on 20 fixed episodes of the
  final phase, scored at the end: its best model and its last, beside the baselines, 10 episodes per
  case, the same seeded episodes for every controller. Rows `..., last model` are the last models.
  The baselines' columns are the same controllers on the same episodes (deterministic: one value
  each); lqr_reward is the LQR on the reward's own weights (docs/bounds.md).
runs:
  - name: "s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train seed={seed} algo.velocity_weight_scale=64 algo.select_on=training progress_bar=false
      final_eval.baselines=[lqr,lqr_reward,mpc,pi,feedforward]
      final_eval.cases=[nominal,step,mismatch_ea_low,mismatch_ea_high,mismatch_fb_low,mismatch_fb_high,mismatch_j_low,mismatch_j_high,mismatch_per_roller,load_disturbance]
    done: ["final_scores.json"]
  - name: baselines_nominal
    command: r2r eval case=nominal "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_step
    command: r2r eval case=step "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_ea_low
    command: r2r eval case=mismatch_ea_low "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_ea_high
    command: r2r eval case=mismatch_ea_high "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_fb_low
    command: r2r eval case=mismatch_fb_low "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_fb_high
    command: r2r eval case=mismatch_fb_high "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_j_low
    command: r2r eval case=mismatch_j_low "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_j_high
    command: r2r eval case=mismatch_j_high "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_mismatch_per_roller
    command: r2r eval case=mismatch_per_roller "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: baselines_load_disturbance
    command: r2r eval case=load_disturbance "controllers=[lqr,lqr_reward,mpc,pi,feedforward]" figures=false
  - name: seed_times
    command: python tools/seed_times.py {run_dir}/..
    stdout: times.txt
  - name: seed_scores
    command: python tools/seed_scores.py {run_dir}/..
    stdout: scores.txt
tables:
  - kind: seeds
    runs: ["s{seed}"]
    baselines: [baselines_nominal, baselines_step]
    metrics: [nominal:tension_mae, nominal:episode_reward, step:step_mae, step:episode_reward, step:rise_time,
              step:settling_time]
    title: "The test cases: apg with the velocity weight x64 over 10 fresh seeds, best and last models, 10 episodes per case"
  - kind: seeds
    runs: ["s{seed}"]
    baselines: [baselines_mismatch_ea_low, baselines_mismatch_ea_high, baselines_mismatch_fb_low, baselines_mismatch_fb_high, baselines_mismatch_j_low, baselines_mismatch_j_high, baselines_mismatch_per_roller, baselines_load_disturbance]
    metrics: [mismatch_ea_low:tension_mae_s2, mismatch_ea_low:tension_mae, mismatch_ea_high:tension_mae_s2, mismatch_ea_high:tension_mae, mismatch_fb_low:tension_mae_s2, mismatch_fb_low:tension_mae, mismatch_fb_high:tension_mae_s2, mismatch_fb_high:tension_mae, mismatch_j_low:tension_mae_s2, mismatch_j_low:tension_mae, mismatch_j_high:tension_mae_s2, mismatch_j_high:tension_mae, mismatch_per_roller:tension_mae_s2, mismatch_per_roller:tension_mae, load_disturbance:tension_mae_s2, load_disturbance:tension_mae]
    title: "Mismatch and disturbance cases: section-2 MAE and line MAE (N), the same runs"
  - kind: output
    runs: [seed_times]
    speed: true
    title: "Training wall time per seed (two seeds at a time on the 2 cores, one torch thread each)"
  - kind: output
    runs: [seed_scores]
    title: "Every seed: best and last models beside the baselines of its own final evaluation"
