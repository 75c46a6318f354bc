# `r2r report runs=[DIR,...] out=DIR`: the paper's tables and figures from result folders.
runs: [runs]                 # folders searched recursively for training runs, evals and bounds
out: reports/latest          # report folder (index.md, tables/, figures/)
baselines: [mpc, lqr]        # controllers of Tables 2-3, evaluated when no folder has them
evaluate_missing: true
baseline_overrides: []       # extra eval overrides for those runs, e.g. [case.n_episodes=3]
main_curriculum: three_phase # whose runs are "SAC" in Tables 2-3
episode: 0                   # which evaluation episode the trajectory figures show
stats:                       # multi-seed statistics (rliable) of every group of >= 2 seeds
  baselines: [lqr, mpc, pi, feedforward]  # scored on the runs' own evaluation episodes
  reps: 2000                 # stratified-bootstrap resamples of each 95 % interval
  seed: 0                    # numpy seed of the bootstrap: the same folders give the same numbers

# The paper's Table 4, quoted as the paper's (Tables 2-3 live in conf/case/*.yaml under `paper:`).
paper_ablation:
  three_phase:
    nominal: {tension_mae: 0.0036, tension_rmse: 0.0041}
    step: {step_mae: 0.336, rise_time: 0.12, settling_time: 0.31}
  domain_randomization:
    nominal: {tension_mae: 0.0088, tension_rmse: 0.0108}
    step: {step_mae: 0.533, rise_time: 0.18, settling_time: 0.31}
  vanilla:
    nominal: {tension_mae: 0.0036, tension_rmse: 0.0042}
    step: {step_mae: 0.872, rise_time: null, settling_time: 0.31}

hydra:
  run:
    dir: ${out}
  output_subdir: null
  job:
    chdir: false
