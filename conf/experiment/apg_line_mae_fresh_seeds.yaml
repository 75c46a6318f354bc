# The line-MAE variant as it stood before its Polyak averaging, `r2r train algo=apg_line_mae
# algo.polyak=0 seed=S` (conf/algo/apg_line_mae.yaml: the default
# learner apg with an absolute tension term of 1e4 beyond a 0.01 N deadband, stepped sections x 1.05;
# episodes weighed by 1 / (shortfall + c), c geometric from 3000 to 1e6; constant step size 1e-2;
# backtracking 4; the best model selected on that training objective over 20 fixed episodes of the
# final phase) on fresh seeds, drawn at random once its development was done
# (python3 -c "import secrets; print(sorted(secrets.randbelow(10**6) for _ in range(10)))" on
# 2026-12-18 at 15:09 UTC; its development seeds were 7, 8, 206130 and 87156; none of the earlier
# studies' seeds). Each seed is one `r2r train algo=apg_line_mae algo.polyak=0 seed=S`, its best and last models
# scored at the end beside LQR, the reward-weighted LQR (lqr_reward), MPC, PI and the feed-forward in
# the same evaluations (the same seeded episodes), on both test cases and on every mismatch and
# disturbance case; the table is IQM and mean over the seeds with rliable's 95 % stratified-bootstrap
# intervals.
#   R2R_RUNS=/data/r2r r2r reproduce apg_line_mae_fresh_seeds --jobs 2
seeds: [44314, 274657, 293044, 473469, 536688, 564387, 578702, 647067, 688098, 927941]
title: "The line-MAE variant without averaging (apg_line_mae, polyak 0) on 10 fresh seeds: `r2r train algo=apg_line_mae algo.polyak=0 seed=S`, 3.2M env steps (100 iterations) per seed"
description: >
  Seeds 44314, 274657, 293044, 473469, 536688, 564387, 578702, 647067, 688098 and 927941, drawn at random after development (development seeds: 7, 8, 206130 and 87156).
  Each seed is `r2r train algo=apg_line_mae algo.polyak=0 seed=S`, the labelled line-MAE variant of the default
  learner (apg with an absolute tension term beyond a 0.01 N deadband; episodes weighed by
  1 / (shortfall + c), c moving geometrically from 3000 to 1e6; constant step size 1e-2;
  backtracking; the best model is the one of highest negated training objective on 20 fixed
  episodes of the final phase), scored at the end: its best model and its last, beside the
  baselines, 10 episodes per case, the same seeded episodes for every controller. Rows `..., last
  model` are the last models. The baselines' columns are the same controllers on the same episodes
  (deterministic: one value each); lqr_reward is the LQR on the reward's own weights (docs/bounds.md).
runs:
  - name: "s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train algo=apg_line_mae algo.polyak=0 seed={seed} progress_bar=false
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
    title: "The test cases: apg_line_mae over 10 fresh seeds, best and last models, 10 episodes per case"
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
