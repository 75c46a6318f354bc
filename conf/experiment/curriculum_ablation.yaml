# The paper's Table 4: the paper's SAC recipe with each training strategy, three seeds, at the
# paper's budget (nine runs of the fast SAC in one lockstep job; many hours on a CPU).
title: "Table 4: the curriculum ablation, paper's SAC recipe, 500k steps, seeds 42-44"
description: >
  `r2r ablate algo=fast_sac` trains the three curricula (three-phase, domain randomisation,
  vanilla) x three seeds in lockstep and scores each run's best model on both test cases; the
  table summarises each curriculum over its seeds, the baselines beside it on the same episodes.
runs:
  - name: ablate
    command: OMP_NUM_THREADS=1 r2r ablate algo=fast_sac algo.bf16=true "algo.seeds=[42,43,44]" ablate_dir={run_dir}
    done: [table4_ablation.md]
  - name: baselines_nominal
    command: r2r eval case=nominal "controllers=[lqr,mpc,pi,feedforward]" figures=false
  - name: baselines_step
    command: r2r eval case=step "controllers=[lqr,mpc,pi,feedforward]" figures=false
tables:
  - kind: seeds
    runs: [ablate]
    baselines: [baselines_nominal, baselines_step]
    metrics: [nominal:tension_mae, nominal:tension_rmse, step:step_mae, step:rise_time, step:settling_time]
    title: "Each curriculum over its seeds (Table 4's metrics)"
