# `r2r ablate`: the paper's ablation (Sec. 4.5, Table 4) as a Hydra multirun over curriculum x seed.
# Each job trains (conf/train.yaml) and scores the run on both test cases; finished runs are
# skipped and interrupted ones resumed when the same command runs again.
#   r2r ablate                                   # paper budget: 3 curricula x seeds 42, 43, 44
#   r2r ablate preset=quick seed=42              # minutes, small networks
#   r2r ablate hydra/launcher=parallel           # joblib, n_jobs runs at once on this machine
#   r2r ablate hydra/launcher=slurm              # submitit to a SLURM cluster (pip install r2r-toolkit[slurm])
defaults:
  - train
  - _self_

ablate_dir: runs/ablate/${preset_label}

hydra:
  sweep:
    dir: ${ablate_dir}
    subdir: ${curriculum.name}_s${seed}
  sweeper:
    params:
      curriculum: three_phase,domain_randomization,vanilla
      seed: 42,43,44
