# `r2r bound case=step plant=three_section`: physical limits of a case on a plant
# (docs/bounds.md). Writes bounds.json into the Hydra run dir.
defaults:
  - plant: three_section
  - task: paper
  - case: step
  - _self_

bound:
  rise_horizon: null       # steps after the step instant the rise LPs cover; null = to the episode end
  max_run_up: null         # largest 10 % crossing index searched; null = every one (the bound)
  adjacent_limits: [null, 0.82]   # N; null = other sections unconstrained
  iterations: 3            # successive linearisations at most
  torque_margin: 0.2       # extra rise variant with the residual limit widened by 20 %; 0 = skip
  tracking: true           # MAE/RMSE bounds of a step case
  front_step_mae: []       # N; caps on the stepped section's MAE: the least line MAE at each (docs/bounds.md)

hydra:
  run:
    dir: runs/bound/${case.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: runs/bound_multi/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
