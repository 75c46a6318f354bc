# MASAC: SAC with one actor per roller on its local observation and centralised twin critics
# Q(o_i, s, a_1..a_N, i). Values: MARLOptions (r2r_toolkit/config/algos.py).
#   r2r train algo=masac seed=1
defaults:
  - base_marl
  - _self_

_target_: r2r_toolkit.training.marl.MASAC
name: masac
label: masac
update: sac
critic: central
activation: elu
total_timesteps: 200000
