# MAPPO as a residual on each roller's decentralised PI loop (conf/controller/pi.yaml): a labelled
# variant (residual policy learning), starting from the decentralised baseline instead of the
# feed-forward. Both parts act on the roller's own measurements. Values: MARLOptions.
#   r2r train algo=mappo_pi seed=1
defaults:
  - mappo
  - _self_

label: mappo_pi
name: mappo_pi
base: pi
