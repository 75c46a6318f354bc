# A deterministic actor saved as numpy weights: algo=fast_sac / algo=residual_sac run folders
# (best_actor.npz, last_actor.npz) or r2r export output (export/actor.npz).
#   r2r eval controller=numpy_policy checkpoint=<folder|.npz>   (controller=sac loads these too)
_target_: r2r_toolkit.controllers.learned.NumpyPolicyController
_partial_: true
checkpoint: ${checkpoint}
model: best      # best (a run without one: its last, then export/actor.npz) | last
