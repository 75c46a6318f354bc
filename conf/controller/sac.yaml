# A trained SB3 SAC policy, acting deterministically: r2r eval controller=sac checkpoint=<run dir|.zip>
# (a run dir scores its best model, else its last model).
_target_: r2r_toolkit.controllers.learned.SB3PolicyController
_partial_: true
checkpoint: ${checkpoint}
device: cpu
