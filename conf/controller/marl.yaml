# A trained multi-agent policy, decentralised: each roller acts on its own local observation.
#   r2r eval controller=marl checkpoint=<algo=mappo|ippo|isac|masac run dir | its .npz>
#   r2r eval controller=marl checkpoint=<run dir> plant=six_section   # a shared policy on another line
_target_: r2r_toolkit.controllers.marl.MARLController
_partial_: true
checkpoint: ${checkpoint}
model: best      # best (chosen on the selection episodes) | last
