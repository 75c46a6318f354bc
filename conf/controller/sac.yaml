# A trained SAC policy of any SAC learner, acting deterministically:
#   r2r eval controller=sac checkpoint=<run dir | .zip | .npz>
# An algo=sac run dir loads its SB3 model (best_model.zip, last_model.zip); an algo=fast_sac or
# algo=residual_sac run folder its numpy actor (best_actor.npz, last_actor.npz). A lockstep run dir
# of one member scores that member; of several, the error lists the member folders to pick.
#   r2r eval controller=sac checkpoint=<run dir> controller.model=last   # the last model, not the best
_target_: r2r_toolkit.controllers.learned.sac_policy
_partial_: true
checkpoint: ${checkpoint}
device: cpu      # torch device of an SB3 model
model: best      # best (a run without one: its last) | last
