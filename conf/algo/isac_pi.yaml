# ISAC as a residual on each roller's decentralised PI loop (conf/controller/pi.yaml): a labelled
# variant starting from the decentralised baseline. Values: MARLOptions and conf/algo/isac.yaml.
#   r2r train algo=isac_pi seed=1
defaults:
  - isac
  - _self_

label: isac_pi
name: isac_pi
base: pi
