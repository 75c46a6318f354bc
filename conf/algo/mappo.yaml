# MAPPO: PPO with one actor per roller on its local observation, a centralised critic (the line's
# state seen from each roller). Its values are the defaults of MARLOptions (r2r_toolkit/config/algos.py,
# stated there once with units); every one is an override:
#   r2r train algo=mappo seed=1
#   r2r eval case=step "controllers=[marl,pi,lqr]" checkpoint=<run dir>
defaults:
  - base_marl
  - _self_

_target_: r2r_toolkit.training.marl.MAPPO
name: mappo
label: mappo
update: ppo
critic: central
