# ISAC: SAC with one actor per roller on its local observation and local twin critics Q(o_i, a_i),
# off-policy from a replay of every roller's transitions, on the batched SAC engine of algo=fast_sac
# (single-agent SAC on the rollers' transitions). Its SAC choices are algo=residual_sac's (docs/sac_diagnosis.md):
# the errors in mN units, the critic on symlog(10 r), a Gaussian warm-up around the feed-forward,
# SB3's start (alpha 1, std 1 before tanh), one update of 256 transitions per line step, an anchored actor.
# Values: MARLOptions (r2r_toolkit/config/algos.py); only what differs from them is here.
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
total_timesteps: 100000   # line steps
num_lines: 4
init_std: 1.0             # pre-tanh std at the start (SB3's log-std bias 0)
init_ent_coef: 1.0
batch_size: 256           # roller transitions per update
updates_per_step: 1.0     # one update per line step (the three rollers' transitions feed it)
eval_every: 5000
checkpoint_every: 20000
