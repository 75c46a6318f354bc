"""The learners' options (``conf/algo``): one dataclass per learner, each default stated here once.

These are the ``algo`` nodes' fields, with their units. :mod:`r2r_toolkit.config.schema` derives
the Hydra schemas from them (``algo/base_algo``, ``algo/base_fast_sac``, ``algo/base_ppo``: the
fields plus ``_target_``, ``name`` and ``label``), so a ``conf/algo`` file names its learner and
holds nothing else, and the training code's own dataclasses take their defaults from here:
:class:`~r2r_toolkit.training.fast_sac.sac.SACHyper`, :class:`~r2r_toolkit.training.fast_sac.trainer.Schedule`
and :class:`~r2r_toolkit.training.fast_sac.trainer.LearnerAids` (the training layer sits above
this one, so the values live here and flow up).

Fields that take a bool or a string (``bf16``, ``lockstep``, ``anchor``) are typed ``Any``:
the value stays what was given (``true`` stays a bool); the learner's validation checks it.

This module imports nothing heavy (no torch).
"""

from dataclasses import dataclass, field
from typing import Any, List, Optional


@dataclass
class PaperSAC:
    """SAC as the paper trains it (Sec. 2.4-2.5 and appendix): ``algo=sac`` (SB3) and the fast
    SAC (``algo=fast_sac``, the same update step for step) share these values."""

    total_timesteps: int = 500_000  # env steps per run
    learning_rate: float = 3e-4  # Adam step size of the actor, the critics and the temperature
    gamma: float = 0.99  # discount
    tau: float = 0.005  # Polyak factor of the target critics, every update
    batch_size: int = 256  # transitions per update
    buffer_size: int = 1_000_000  # replay capacity [transitions] (per run)
    learning_starts: int = 10_000  # env steps of uniform random actions in [-1, 1]^N before the first update
    target_entropy: Optional[float] = None  # None: -N (minus the action dimension), as the paper
    net_arch: List[int] = field(default_factory=lambda: [256, 256, 256])  # hidden widths of the actor and both critics
    activation: str = "elu"  # elu | relu | tanh
    hidden_gain: float = 1.4142135623730951  # orthogonal init gain of the hidden layers (sqrt 2)
    actor_out_gain: float = 0.01  # orthogonal init gain of the actor's mean and log-std heads
    critic_out_gain: float = 1.0  # orthogonal init gain of the Q outputs


@dataclass
class SB3SACOptions(PaperSAC):
    """``algo=sac``: Stable-Baselines3 SAC with the paper's values."""

    train_freq: int = 1  # env steps between updates
    gradient_steps: int = 1  # updates per env step
    ent_coef: str = "auto"  # automatic temperature tuning ("auto", "auto_<initial value>" or a number)
    ortho_init: bool = True  # orthogonal init of every Linear layer, biases zero
    n_envs: int = 1  # parallel training envs (DummyVecEnv)
    device: str = "cpu"  # cpu | cuda | auto


@dataclass
class LinearUnitsOptions:
    """Units of the tension and velocity errors the apg actor's linear path multiplies; None: the
    networks' units (``obs_transform``). Adam moves each weight by about its step size, so the unit
    sets how fast that path's gain on the error can grow (docs/apg.md)."""

    tension_error: Optional[float] = None  # N
    velocity_error: Optional[float] = None  # m/s


@dataclass
class ObsTransformOptions:
    """The networks' view of the error features: ``symlog(error / unit)``; None: unchanged."""

    tension_error: Optional[float] = None  # N
    velocity_error: Optional[float] = None  # m/s
    keep: Optional[List[str]] = None  # observation blocks the networks see (the rest: 0); None: all (OBS_BLOCKS in controllers/obs_transform.py)


@dataclass
class FastSACOptions(PaperSAC):
    """``algo=fast_sac``: the paper's SAC in the batched trainer, E runs in lockstep.

    The first block is how the update is computed (the same numbers either way, up to bf16);
    the second what the learner owns around the update: all off by default (the paper's run),
    ``algo=residual_sac`` sets them.
    """

    bf16: Any = "auto"  # bfloat16 network arithmetic (weights and Adam stay fp32): auto (where the CPU has AMX-BF16) | true | false
    optimizer_impl: str = "fused"  # fused | foreach | default (torch.optim.Adam; with the C kernels: one C call per network)
    engine: str = "manual"  # manual (hand-written MLP backward, bf16 weight copies) | autograd (same numbers)
    elu_kernel: str = "auto"  # manual engine's C kernels (fused ELU, small steps): auto (where a C compiler is found) | c | eager
    amx: str = "auto"  # manual engine, bf16: hidden layers on Intel AMX (same bits as torch.bmm): auto | on | off
    seeds: Optional[List[int]] = None  # seeds run in lockstep; None: [seed]
    curricula: Optional[List[str]] = None  # conf/curriculum names crossed with seeds; None: [curriculum]
    lockstep: Any = "auto"  # r2r ablate: members in one process: auto (only on CUDA) | true | false
    # --- what the learner owns around the update
    actor_learning_rate: Optional[float] = None  # Adam step size of the actor and temperature; None: learning_rate
    init_ent_coef: float = 1.0  # initial temperature alpha (SB3 auto: 1)
    init_log_std: float = 0.0  # initial bias of the actor's log-std head (SB3: 0, std 1 before tanh)
    eval_on: str = "phase"  # evaluation episodes (and the best model) on: phase (the current one, the paper's) | final (the last phase)
    selection_episodes: Optional[int] = None  # selection episodes per evaluation; None: eval.n_episodes (5, the paper's)
    actor_starts: int = 0  # env steps before the actor's first update (critic burn-in from learning_starts on)
    warmup: str = "uniform"  # warm-up actions: uniform in [-1, 1]^N | gaussian (std warmup_std, around zero residual)
    warmup_std: float = 0.1  # std of the Gaussian warm-up actions (normalised action units)
    reward_scale: float = 1.0  # the critic's reward: reward_scale * r ...
    reward_transform: str = "linear"  # ... linear | symlog | sqrt (of reward_scale * r)
    anchor: Any = "off"  # off | train (actor mean m(s) - m(s on its reference), trained so) | deploy (the saved policy only)
    actor_polyak: Optional[float] = None  # deployed actor = Polyak average (avg += actor_polyak (actor - avg)); None: the live actor
    base: str = "feedforward"  # the action is a residual on: feedforward (the paper's) | lqr (the tuned LQR, conf/controller/lqr.yaml: a labelled variant)
    residual_scale: float = 1.0  # base=lqr: the line gets clip(a_LQR + residual_scale a, -1, 1) (the residual's authority)
    critic_arch: Optional[List[int]] = None  # hidden widths of both critics; None: net_arch (the paper's: one size for all)
    gradient_steps: int = 1  # updates per env step after the warm-up (the update-to-data ratio; SB3's gradient_steps)
    n_step: int = 1  # steps per critic target: sum_k<n gamma^k r + gamma^n V (cut at episode ends); 1: SB3's one-step target
    obs_transform: Optional[ObsTransformOptions] = field(default_factory=ObsTransformOptions)


@dataclass
class PPONetOptions:
    """An rsl-rl ``MLPModel`` (the critic; the actor adds its distribution)."""

    hidden_dims: List[int] = field(default_factory=lambda: [128, 128])  # hidden widths
    activation: str = "elu"  # torch.nn activation, by rsl-rl's name
    obs_normalization: bool = True  # empirical normaliser: needed, tension errors are ~1e-3 of the raw obs scale


@dataclass
class PPOActorOptions(PPONetOptions):
    """The actor: an MLP with a Gaussian over the normalised action."""

    init_std: float = 0.05  # Gaussian std of the normalised action (fixed 0.05 beat a learned 0.02 at every scoring)
    learn_std: bool = False  # false: the std stays at init_std for the whole run (true: learned, starting there)
    min_std: Optional[float] = None  # floor of the learned std (None: none; rsl-rl clamps it in each forward)
    output_gain: float = 0.01  # scale of the initial mean head (0.01: starts at feed-forward only)


@dataclass
class PPOAlgorithmOptions:
    """``rsl_rl.algorithms.PPO`` arguments."""

    learning_rate: float = 1e-4  # Adam step size (3e-5 learns slower and no better; 3e-4 drifts off feed-forward)
    num_learning_epochs: int = 5  # passes over each rollout
    num_mini_batches: int = 4  # mini-batches per pass
    clip_param: float = 0.2  # PPO ratio clip
    gamma: float = 0.99  # discount
    lam: float = 0.95  # GAE lambda
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.0
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True
    schedule: str = "fixed"  # fixed | adaptive (KL-driven: with std 0.02 it raised the rate to 1e-2 and diverged)
    desired_kl: Optional[float] = 0.01  # the adaptive schedule's KL target


@dataclass
class PPOOptions:
    """``algo=ppo``: rsl-rl PPO on the batched torch line.

    Env steps of a run = ``max_iterations * num_steps_per_env * num_envs`` (line steps; the
    per-roller view has N agents per line).
    """

    view: str = "centralised"  # centralised (one policy for the line) | per_roller (shared, N agents per line)
    local_ratio: float = 0.0  # per_roller: weight of each roller's own reward share, in [0, 1]
    num_envs: int = 512  # lines simulated at once
    num_steps_per_env: int = 128  # rollout length per line per iteration [steps] (32/64: noisier updates, ended lower)
    max_iterations: int = 30  # PPO iterations (30 x 128 x 512 = 1.97 M line steps)
    device: str = "cpu"  # cpu | cuda | cuda:0 ...
    dtype: str = "float32"  # plant state: float32 | float64
    torch_threads: int = 1  # torch.set_num_threads (CPU)
    save_interval: int = 20  # iterations between checkpoints (the last is always saved)
    init_at_random_ep_len: bool = True  # stagger the first episodes so resets spread over time
    eval_episodes: int = 10  # nominal-case episodes scored at the end (0: skip)
    eval_interval: int = 3  # iterations between scorings of the deterministic policy on the case (0: never); eval_curve.csv
    lr_final: Optional[float] = None  # schedule fixed: rate reached linearly at the last iteration (None: constant; 1e-5 did not help)
    keep_best: bool = True  # policy.pt = the scoring with the best validation score (other seeds); policy_last.pt = last
    verbose: bool = False  # print rsl-rl's per-iteration report
    actor: PPOActorOptions = field(default_factory=PPOActorOptions)
    critic: PPONetOptions = field(default_factory=PPONetOptions)
    algorithm: PPOAlgorithmOptions = field(default_factory=PPOAlgorithmOptions)


@dataclass
class MARLOptions:
    """``algo=mappo | ippo | isac | masac``: one policy per roller on the per-roller view
    (:mod:`r2r_toolkit.training.marl`). Each roller acts on its own 12-feature local observation;
    the critic sees the same (``critic=local``) or the whole line (``critic=central``).

    Env steps are line steps (every line of the batch counts: ``num_lines`` per batched step);
    each line step gives N agent transitions.
    """

    update: str = "ppo"  # ppo (clipped surrogate, GAE) | sac (squashed Gaussian, twin critics, automatic temperature)
    critic: str = "central"  # central (local obs + the line's 7N+1 state [+ every roller's action], agent one-hot) | local
    sharing: str = "shared"  # shared (one network for every roller: runs on a line of any length) | per_agent
    local_ratio: float = 0.0  # weight of each roller's own reward share against the line reward, in [0, 1]
    env_backend: str = "batched"  # batched (the torch line, all lines one tensor) | pettingzoo (one R2RParallelEnv per line)
    num_lines: int = 64  # lines simulated at once
    total_timesteps: int = 1_500_000  # line steps of the run (all lines together; PPO's: about 8 min on one core)
    plants: Optional[List[str]] = None  # train on a mix of conf/plant lines (num_lines each; shared, local critic); None: plant
    net_arch: List[int] = field(default_factory=lambda: [64, 64])  # hidden widths of the actor and the critics
    activation: str = "tanh"  # tanh | elu | relu
    learning_rate: float = 3e-4  # Adam step size (actor, critics, temperature)
    gamma: float = 0.99  # discount
    reward_scale: float = 10.0  # the critic's reward: reward_scale * r ...
    reward_transform: str = "symlog"  # ... linear | symlog (of reward_scale * r); the env's reward is unchanged
    obs_transform: ObsTransformOptions = field(
        default_factory=lambda: ObsTransformOptions(tension_error=0.05, velocity_error=1e-4))
    init_std: float = 0.1  # initial exploration std [normalised action] (ppo: Gaussian std; sac: pre-tanh std)
    actor_out_gain: float = 0.01  # orthogonal init gain of the actor's mean head (0.01: starts at the feed-forward)
    anchor: bool = True  # actor mean m(o) - m(o on its reference): exactly the feed-forward whenever the roller is on it
    base: str = "feedforward"  # what the learned residual adds to: feedforward (the paper's) | pi (each roller's decentralised PI, conf/controller/pi.yaml)
    # --- ppo
    num_steps: int = 64  # rollout length per line per iteration [steps]
    epochs: int = 5  # passes over each rollout
    minibatches: int = 4  # mini-batches per pass
    clip: float = 0.2  # ratio clip
    gae_lambda: float = 0.95
    value_coef: float = 1.0
    entropy_coef: float = 0.0
    max_grad_norm: float = 1.0
    learn_std: bool = True  # ppo: the std is a learned parameter per group (false: fixed at init_std)
    # --- sac
    engine: str = "fast"  # fast (critic=local: the batched SAC engine of algo=fast_sac) | autograd (torch autograd; what critic=central uses)
    warmup_std: float = 0.1  # std of the Gaussian warm-up actions around the feed-forward [normalised action]
    batch_size: int = 1024  # agent transitions per update
    buffer_size: int = 200_000  # line steps kept (each holds N agent transitions)
    learning_starts: int = 5_000  # line steps of Gaussian warm-up (std init_std) before the first update
    updates_per_step: float = 0.125  # gradient steps per line step
    tau: float = 0.005  # Polyak factor of the target critics
    target_entropy: Optional[float] = None  # per roller; None: -1 (minus its action dimension)
    init_ent_coef: float = 0.1  # initial temperature
    # --- evaluation and checkpoints
    eval_every: int = 50_000  # line steps between evaluations on the selection episodes
    selection_episodes: int = 20  # fixed selection episodes (seed + eval.seed; the final phase's references)
    checkpoint_every: int = 250_000  # line steps between checkpoints (the last is always written)
    torch_threads: int = 1  # torch.set_num_threads


@dataclass
class APGOptions:
    """``algo=apg``: analytic policy gradients through the differentiable line (:mod:`r2r_toolkit.training.apg`)."""

    total_timesteps: int = 3_200_000  # env steps; one iteration is num_envs full episodes (64 x 500 = 32,000)
    num_envs: int = 64  # episodes per gradient step (B lines rolled out together)
    learning_rate: float = 1.0e-2  # Adam, at the first iteration (2e-2 diverged with 128-wide layers: docs/apg.md)
    final_learning_rate: float = 1.0e-3  # cosine decay to it at the last iteration (= learning_rate: constant)
    objective: str = "log_cost"  # log_cost: mean log(R_max - R) over episodes (each episode's relative gain) | return: mean R
    log_cost_offset: float = 1.0e-3  # c > 0 of log_cost, mean log(R_max - R + c): episodes whose shortfall is well below c weigh alike, as in return
    log_cost_offset_final: Optional[float] = None  # c at the last iteration (geometric from log_cost_offset; the selection uses it); None: constant
    grad_clip: float = 1.0  # global gradient-norm clip (0: none); a non-finite gradient is never applied
    bptt_window: Optional[int] = None  # steps per back-propagation window (truncated BPTT); None: the whole episode
    polyak: float = 0.0  # in [0, 1): the deployed actor is this Polyak average of the iterates (0: the iterate itself)
    grad_decay: float = 1.0  # in (0, 1]: the state's gradient is multiplied by it at every step back (1: the exact gradient)
    state_grad_clip: Optional[float] = None  # > 0: each episode's state gradient clipped to this norm at every step back; None: never
    backtracking: int = 0  # >= 0: halve a step up to this many times until the iteration's own episodes do not get worse (0: off)
    tension_abs_weight: float = 0.0  # N, >= 0: the training objective adds -scale w_T k mean_i max(|T_i - T_ref,i| - deadband, 0) a step (0: the reward alone)
    tension_abs_deadband: float = 0.1  # N: tension errors below it add nothing to that term
    tension_abs_step_weight: float = 1.0  # > 0: that term weighs the sections whose reference steps in the episode by it
    velocity_weight_scale: float = 1.0  # > 0: the training objective weighs the reward's velocity term w_v by it (1: the reward's own)
    init_actor: Optional[str] = None  # an actor .npz of the same shape (a run's last_actor.npz) to start from; None: the feed-forward
    net_arch: List[int] = field(default_factory=lambda: [64, 64])  # hidden widths (ELU)
    out_gain: float = 1.5  # actions clip(out_gain tanh(z), -1, 1); above 1 the actor reaches the torque bounds
    out_scale: float = 0.0  # orthogonal gain of the output layer; 0: zero weights (the first policy is the feed-forward)
    linear_path: bool = True  # add a linear feedback of the uncompressed scaled errors to the pre-tanh output (zero at start)
    linear_units: LinearUnitsOptions = field(  # the linear path's error units (velocity: the networks')
        default_factory=lambda: LinearUnitsOptions(tension_error=0.02))
    obs_transform: ObsTransformOptions = field(
        default_factory=lambda: ObsTransformOptions(tension_error=1.0, velocity_error=1.0e-4))
    eval_every: int = 5  # iterations between evaluations on the selection episodes
    select_on: str = "objective"  # best model: max of the negated training objective (objective), of the mean return (return), or of the negated objective with the absolute term (training)
    selection_episodes: int = 20  # fixed selection episodes (seed + eval.seed; the final phase's references)
    checkpoint_every: int = 10  # iterations between checkpoints (the last is always written)
