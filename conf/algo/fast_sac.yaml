# The paper's SAC (the same update as algo=sac, step for step) in the batched fast trainer:
# twin critics as one bmm network, fused Adam, tensor replay buffer, E runs in lockstep.
# Its values are the defaults of FastSACOptions (r2r_toolkit/config/algos.py, stated there once
# with units; the paper's shared with algo=sac): the paper's networks and budget, bf16 where the
# CPU has AMX-BF16, and none of the learner's aids around the update (algo=residual_sac sets them).
# Every one is an override:
#   r2r train algo=fast_sac seed=43
#   r2r train algo=fast_sac algo.seeds=[42,43,44] algo.curricula=[vanilla,domain_randomization,three_phase]
defaults:
  - base_fast_sac
  - _self_

_target_: r2r_toolkit.training.learners.FastSAC   # the learner (validate + train)
name: fast_sac
label: fast_sac
