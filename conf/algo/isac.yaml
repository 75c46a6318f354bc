# ISAC: SAC with one actor per roller on its local observation and local twin critics Q(o_i, a_i),
# off-policy from a replay of every roller's transitions. Values: MARLOptions (r2r_toolkit/config/algos.py).
#   r2r train algo=isac seed=1
defaults:
  - base_marl
  - _self_

_target_: r2r_toolkit.training.marl.ISAC
name: isac
label: isac
update: sac
critic: local
activation: elu
total_timesteps: 200000
