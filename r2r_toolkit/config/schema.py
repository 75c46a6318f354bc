"""Structured-config schemas, registered with Hydra's ConfigStore.

They give every config group its typed fields, so a misspelt key or a value of the wrong type
fails when Hydra composes the config. Range checks (N >= 1, EA > T, L > 0, ...) live in the
dataclasses of the plant and task, and :func:`r2r_toolkit.config.validate` runs them right after
composition, so a bad value stops the command with a one-line message before any work starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class PlantSchema:
    """The web line (see :class:`r2r_toolkit.plant.PlantParams`; SI units)."""

    name: str = "three_section"
    n_sections: int = 3
    E: float = 200e6  # Young's modulus [Pa]
    A: float = 1.2e-5  # cross-section [m^2]
    R: Any = 0.04  # roller radius [m], scalar or one per roller
    J: Any = 0.95  # roller inertia [kg m^2], scalar or one per roller
    f_b: Any = 10.0  # friction [N m s/rad], scalar or one per roller
    L: Any = 1.0  # span length [m], scalar or one per span
    dt: float = 0.01  # control period [s]
    T_in: float = 0.0  # tension entering span 1 [N]
    T_out: float = 0.0  # tension beyond the last roller [N]
    integrator: str = "euler"  # euler | rk4
    substeps: int = 1


@dataclass
class RewardSchema:
    """The paper's reward weights (see :class:`r2r_toolkit.task.RewardSpec`)."""

    w_T: float = 100.0
    w_v: float = 1000.0
    w_c: float = 0.1
    w_s: float = 0.5
    w_viol: float = 100.0
    w_succ: float = 1.0
    scale: float = 0.01
    tension_bounds: List[float] = field(default_factory=lambda: [10.0, 50.0])
    success_tension: float = 0.5
    success_velocity: float = 0.001
    effort_signal: str = "smoothed"
    violation: str = "hinge"


@dataclass
class TaskSchema:
    """The MDP options (see :class:`r2r_toolkit.task.TaskSpec`)."""

    max_steps: int = 500
    action_mode: str = "residual"
    u_scale: float = 2.0
    ema_beta: float = 0.7
    noise_std: float = 0.05
    noise_on: str = "torque"
    T_nominal: float = 30.0
    T_range: float = 40.0
    v_nominal: float = 0.01
    v_range: float = 0.02
    error_gain: float = 1.0
    tension_hard_limits: List[float] = field(default_factory=lambda: [0.0, 200.0])
    velocity_hard_limits: List[float] = field(default_factory=lambda: [-0.1, 0.5])
    obs_clip: float = 50.0
    init_tension_std: float = 0.0
    init_velocity_std: float = 0.0
    reward: RewardSchema = field(default_factory=RewardSchema)


@dataclass
class StepSchema:
    """A reference step (see :class:`r2r_toolkit.task.ReferenceStep`)."""

    time: float = 0.5
    value: float = 40.0
    section: int = 1
    target: str = "tension"


@dataclass
class ScheduleSchema:
    """A deterministic reference: initial values plus steps."""

    tension: Any = 30.0
    v0: float = 0.01
    steps: List[StepSchema] = field(default_factory=list)


#: how a settling band is sized: % of the step | % of the final reference
SETTLING_BANDS = ("step", "final")


@dataclass
class MetricWindowSchema:
    """Windows and bands of the step metrics (the paper does not define them)."""

    settling_band_pct: float = 2.0  # settling band, % of the step size (or of the final value)
    settling_band: str = "step"     # step: % of the step size | final: % of the final reference
    rise_low_pct: float = 10.0
    rise_high_pct: float = 90.0
    adjacent_band: float = 0.1  # band [N] for the adjacent sections' disturbance settling
    steady_state_fraction: float = 0.2  # the tail of the episode the steady-state error averages over


@dataclass
class CaseSchema:
    """A test case: a reference, an episode count and the seed of its noise."""

    name: str = "nominal"
    description: str = ""
    reference: ScheduleSchema = field(default_factory=ScheduleSchema)
    n_episodes: int = 10
    seed: int = 2024
    stepped_section: Optional[int] = None  # 1-based, for step metrics
    noise: bool = True
    metrics: MetricWindowSchema = field(default_factory=MetricWindowSchema)
    paper: Any = None  # the paper's numbers for this case, keyed by controller then metric
    line: Any = None  # {scale: {E|A|R|J|f_b|L: factor}}: the simulated line differs from the design line
    disturbance: Any = None  # [{roller, torque [N m], time [s], duration [s] | null}]: unmeasured load torques


@dataclass
class SacSchema:
    """Stable-Baselines3 SAC hyper-parameters (paper Sec. 2.4-2.5 and appendix)."""

    name: str = "sac"
    label: str = "sac"  # how tables name this learner
    total_timesteps: int = 500_000
    learning_rate: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    learning_starts: int = 10_000  # uniform random warm-up steps
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str = "auto"
    target_entropy: Optional[float] = None  # None: -N (minus the action dimension)
    net_arch: List[int] = field(default_factory=lambda: [256, 256, 256])  # actor and both critics
    activation: str = "elu"  # elu | relu | tanh
    ortho_init: bool = True
    hidden_gain: float = 1.4142135623730951  # orthogonal gain of hidden layers (sqrt 2)
    actor_out_gain: float = 0.01  # mean and log-std heads
    critic_out_gain: float = 1.0  # Q outputs
    n_envs: int = 1
    device: str = "cpu"


@dataclass
class PhaseSchema:
    """One curriculum phase: its reference distribution, in force until progress ``end``."""

    end: float = 1.0  # fraction of total_timesteps at which the phase ends
    tension_range: List[float] = field(default_factory=lambda: [27.0, 33.0])  # N
    velocity_range: List[float] = field(default_factory=lambda: [0.0095, 0.0105])  # m/s
    step_probability: float = 0.1
    step_time_range: List[float] = field(default_factory=lambda: [0.1, 0.6])  # episode fractions


@dataclass
class CurriculumSchema:
    """A training curriculum: phases switched by training progress."""

    name: str = "three_phase"
    description: str = ""
    phases: List[PhaseSchema] = field(default_factory=lambda: [PhaseSchema()])


def register() -> None:
    """Store the schemas as ``<group>/base_<group>`` so group files can extend them."""
    cs = ConfigStore.instance()
    cs.store(group="plant", name="base_plant", node=PlantSchema)
    cs.store(group="task", name="base_task", node=TaskSchema)
    cs.store(group="case", name="base_case", node=CaseSchema)
    cs.store(group="algo", name="base_algo", node=SacSchema)
    cs.store(group="curriculum", name="base_curriculum", node=CurriculumSchema)
