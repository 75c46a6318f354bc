# `r2r ablate`: train and score every variant x seed of an ablation (conf/ablation/), then table
# it. Each job trains (conf/train.yaml) and scores the run on both test cases; finished runs are
# skipped and interrupted ones resumed when the same command runs again.
#   r2r ablate                                   # ablation=curriculum: the paper's Table 4, 3 x seeds 42, 43, 44
#   r2r ablate ablation=warmup                   # one factor of docs/sac_diagnosis.md (conf/ablation/*.yaml)
#   r2r ablate preset=quick seed=42              # minutes, small networks, one seed
#   r2r ablate hydra/launcher=parallel           # joblib, n_jobs runs at once on this machine
#   r2r ablate hydra/launcher=slurm              # submitit to a SLURM cluster (pip install r2r-toolkit[slurm])
# With a fast_sac learner (algo=fast_sac, algo=residual_sac) and algo.lockstep=true (auto: on CUDA
# only, one run per process being the faster on a CPU) the seeds of a variant train in lockstep in
# one process (and the curricula too, for ablation=curriculum).
defaults:
  - train
  - ablation: curriculum
  - _self_
  - override algo: sac   # the ablations are of the SAC recipe (each ablation's base names its learner)

ablate_dir: runs/ablate/${ablation.name}/${preset_label}
ablation_variant: null   # set per job by `r2r ablate` (recorded in each run's config.yaml)
only: null               # a list of variant names: run only those (e.g. only=[uniform]); null: all
