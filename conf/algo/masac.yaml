# MASAC: SAC with one actor per roller on its local observation and centralised twin critics
# Q(o_i, s, a_1..a_N, i) (the actor's gradient through every roller's current action), in torch
# autograd. Otherwise algo=isac's choices. Values: MARLOptions (r2r_toolkit/config/algos.py).
#   r2r train algo=masac seed=1
defaults:
  - base_marl
  - _self_

_target_: r2r_toolkit.training.marl.MASAC
name: masac
label: masac
update: sac
critic: central
engine: autograd
activation: elu
total_timesteps: 100000
num_lines: 4
init_std: 1.0
init_ent_coef: 1.0
batch_size: 256
updates_per_step: 1.0
eval_every: 5000
checkpoint_every: 20000
