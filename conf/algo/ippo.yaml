# IPPO: PPO with one actor per roller on its local observation and a local critic (the roller's own
# observation only): nothing centralised, so it also trains on a mix of line lengths (algo.plants).
# Values: MARLOptions (r2r_toolkit/config/algos.py).
#   r2r train algo=ippo seed=1
#   r2r train algo=ippo "algo.plants=[three_section,six_section]"
defaults:
  - base_marl
  - _self_

_target_: r2r_toolkit.training.marl.IPPO
name: ippo
label: ippo
update: ppo
critic: local
