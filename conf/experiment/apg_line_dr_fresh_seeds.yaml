# The default learner on a randomised line, `r2r train seed=S curriculum=three_phase_line_dr_cases
# algo.backtracking=4` (algo=apg with every other default; at every training episode E and f_b x
# U(0.7, 1.3), J x U(0.8, 1.2), the mismatch cases' own ranges; each Adam step halved up to 4 times
# while it worsens its own episodes), on fresh seeds drawn at random once this variant's development
# was done (python3 -c "import secrets; print(sorted(secrets.randbelow(10**6) for _ in range(10)))"
# on 2026-12-18 at 04:07 UTC; its tuning seeds were 7 and 8; none of the earlier studies' seeds).
# Item 4 of "learning you can trust" asks of it: section-2 and line MAE at or below the tuned LQR's on
# every mismatch and disturbance case. Scored as apg_select_fresh_seeds (same baselines, same cases).
#   R2R_RUNS=/data/r2r r2r reproduce apg_line_dr_fresh_seeds --jobs 2
seeds: [5437, 138015, 168661, 275834, 485299, 495249, 643367, 722300, 770182, 902976]
title: "The default learner on a line randomised over the mismatch cases' ranges (apg, backtracking) on 10 fresh seeds: `r2r train seed=S curriculum=three_phase_line_dr_cases algo.backtracking=4`"
description: >
  Seeds 5437, 138015, 168661, 275834, 485299, 495249, 643367, 722300, 770182 and 902976, drawn at
  random after development (tuning seeds: 7 and 8). Each seed is `r2r train seed=S
  curriculum=three_phase_line_dr_cases algo.backtracking=4`: the default learner (apg, 100
  iterations of 64 whole episodes, the three-phase curriculum), each training episode on a line
  drawn with E and f_b x U(0.7, 1.3) and J x U(0.8, 1.2) (per roller for f_b and J), each Adam step
  halved up to 4 times while it worsens the iteration's own episodes; selection on 20 fixed
  episodes of the final phase on the design line. Scored at the end: its best model and its last,
  beside the baselines, 10 episodes per case, the same seeded episodes for every controller. Rows
  `..., last model` are the last models. The baselines' columns are the same controllers on the
  same episodes (deterministic: one value each).
runs:
  - name: "s{seed}"
    command: >-
      OMP_NUM_THREADS=1 r2r train seed={seed} curriculum=three_phase_line_dr_cases algo.backtracking=4 progress_bar=false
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
    title: "The test cases: apg on randomised lines (mismatch ranges, backtracking) over 10 fresh seeds, best and last models, 10 episodes per case"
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
