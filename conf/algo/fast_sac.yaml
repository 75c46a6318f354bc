# The paper's SAC (the same update as algo=sac, step for step) in the batched fast trainer:
# twin critics as one bmm network, fused Adam, tensor replay buffer, E runs in lockstep.
#   r2r train algo=fast_sac seed=43
#   r2r train algo=fast_sac algo.seeds=[42,43,44] algo.curricula=[vanilla,domain_randomization,three_phase]
_target_: r2r_toolkit.training.learners.FastSAC   # the learner (validate + train)
name: fast_sac
label: fast_sac
total_timesteps: 500000   # env steps per run
learning_rate: 3.0e-4     # Adam, actor, critics and temperature
gamma: 0.99
tau: 0.005                # Polyak factor of the target critics, every step
batch_size: 256
buffer_size: 1000000      # per run
learning_starts: 10000    # uniform random actions in [-1, 1]^N before the first update
target_entropy: null      # null: -N
net_arch: [256, 256, 256] # hidden layers of the actor and of both critics
activation: elu           # elu | relu | tanh
hidden_gain: 1.4142135623730951  # orthogonal init gains, as algo=sac
actor_out_gain: 0.01
critic_out_gain: 1.0
bf16: auto                # bfloat16 network arithmetic (weights and Adam stay fp32): auto = where the CPU has AMX-BF16 (faster there, slower without) | true | false
optimizer_impl: fused     # fused | foreach | default (torch.optim.Adam; fused with the C kernels: one C call per network)
engine: manual            # manual (hand-written MLP backward, bf16 weight copies) | autograd (same numbers)
elu_kernel: auto          # manual engine, all C kernels (fused ELU, small steps): auto (where a C compiler is found, else eager) | c | eager
amx: auto                 # manual engine, bf16: hidden layers on Intel AMX (same bits as torch.bmm): auto (where the CPU has it) | on | off
seeds: null               # list of seeds run in lockstep; null: [seed]
curricula: null           # list of conf/curriculum names crossed with seeds; null: [curriculum]
lockstep: auto            # r2r ablate: members in one lockstep process: auto (only on CUDA; on a CPU one run per process measured faster) | true | false
# --- what the learner owns around the update (off here: the paper's run; algo=residual_sac sets them)
actor_learning_rate: null # Adam step of actor and temperature; null: learning_rate
init_ent_coef: 1.0        # initial temperature alpha (SB3 auto: 1)
init_log_std: 0.0         # initial bias of the actor's log-std head (SB3: 0, std 1 before tanh)
eval_on: phase            # evaluation episodes (and the best model) on: phase (the current one, the paper's) | final (the last phase throughout)
selection_episodes: null   # selection episodes per evaluation; null: eval.n_episodes (5, the paper's)
actor_starts: 0           # env steps before the actor's first update (critic burn-in from learning_starts on)
warmup: uniform           # warm-up actions: uniform in [-1, 1]^N | gaussian (std warmup_std, around zero residual)
warmup_std: 0.1
reward_scale: 1.0         # the critic's reward: reward_scale * r ...
reward_transform: linear  # ... linear | symlog(reward_scale * r)
anchor: "off"               # off | train (actor mean m(s) - m(s on its reference), trained so) | deploy (only the saved, deterministic policy)
actor_polyak: null        # deployed actor = Polyak average of the actor (avg += actor_polyak (actor - avg) each update); null: the live actor (the paper's)
obs_transform:            # the networks' view of the error features: symlog(error / unit); null: unchanged
  tension_error: null     # N
  velocity_error: null    # m/s
