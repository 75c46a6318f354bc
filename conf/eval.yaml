# `r2r eval case=<case> controller=<controller>`: score a controller on a seeded test case.
# Compare form: `r2r eval case=step controllers=[lqr,mpc,pi,feedforward]`.
defaults:
  - plant: three_section
  - task: paper
  - case: nominal
  - controller: lqr
  - _self_

checkpoint: null     # policy checkpoint for learned controllers (controller=sac)
controllers: null    # list of controller configs to compare in one table and one figure
figures: true        # write the PNG figures
figure_episode: 0    # which episode the figures show

hydra:
  run:
    dir: runs/eval/${case.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: runs/eval_multi/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.runtime.choices.controller}
  job:
    chdir: false
