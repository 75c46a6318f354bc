# A deterministic actor saved as numpy weights: algo=fast_sac run folders (best_actor.npz) or
# r2r export output (export/actor.npz).  r2r eval controller=numpy_policy checkpoint=<folder|.npz>
_target_: r2r_toolkit.controllers.learned.NumpyPolicyController
_partial_: true
checkpoint: ${checkpoint}
