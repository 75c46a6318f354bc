# Analytic policy gradients (r2r_toolkit.training.apg): whole episodes of the training curriculum
# rolled out through the differentiable line (the task's own plant core, action path and reward, in
# torch), one Adam step per batch on the exact gradient of the episodes' objective. The actor starts
# at the feed-forward (an anchored residual, as residual_sac's) and learns nothing about the line but
# through its simulated episodes. Model-based (it differentiates the simulator), not model-free RL:
# labelled apg in every table. Its values are the defaults of APGOptions (r2r_toolkit/config/algos.py,
# each stated there once with units); every one is an override:
#   r2r train algo=apg curriculum=three_phase seed=43
#   r2r train algo=apg algo.objective=return      # the plain mean return in place of the log-cost (docs/apg.md)
defaults:
  - base_apg
  - _self_

_target_: r2r_toolkit.training.apg.run.APG   # the learner (validate + train)
name: apg
label: apg
