# What the networks see of the tracking errors: symlog(error / unit) in mN-scale units
# (residual_sac) against the task's own /40 N and /0.02 m/s scaling (the paper's).
name: normalisation
description: "Observation: error features as symlog(e / 0.05 N) (residual_sac) vs the paper's e / 40 N"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  symlog_errors: []
  paper_scaling: [algo.obs_transform.tension_error=null, algo.obs_transform.velocity_error=null]
