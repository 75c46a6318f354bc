"""Structured-config schemas, registered with Hydra's ConfigStore.

They give every config group its typed fields, so a misspelt key or a value of the wrong type
fails when Hydra composes the config. Range checks (N >= 1, EA > T, L > 0, ...) live in the
dataclasses of the plant and task, and :func:`r2r_toolkit.config.validate` runs them right after
composition, so a bad value stops the command with a one-line message before any work starts.

Each schema is derived from the dataclass that states its defaults once: the plant's and the
task's (:class:`~r2r_toolkit.plant.PlantParams`, :class:`~r2r_toolkit.task.TaskSpec`) and the
learners' options (:mod:`r2r_toolkit.config.algos`), so the group files hold only names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, get_type_hints

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from r2r_toolkit.config.algos import APGOptions, FastSACOptions, MARLOptions, PPOOptions, SB3SACOptions
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import RewardSpec, TaskSpec


def schema_of(cls: type, name: str, extra: Sequence[tuple[str, type, Any]] = (),
              nested: dict[str, type] | None = None) -> type:
    """A Hydra schema with the fields and defaults of the dataclass ``cls`` (one place per default).

    ``int``, ``float`` and ``str`` fields keep their type (Hydra checks it at composition); tuples
    become lists; anything else (scalar-or-list fields) is ``Any``. ``extra`` adds
    ``(name, type, default)`` fields first; ``nested`` gives the schema of a dataclass field.
    """
    kinds = {"int": int, "float": float, "str": str}
    fields_ = [(n, t, field(default=d)) for n, t, d in extra]
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if nested and f.name in nested:
            fields_.append((f.name, nested[f.name], field(default_factory=nested[f.name])))
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if isinstance(default, tuple):
            fields_.append((f.name, List[Any], field(default_factory=lambda d=default: list(d))))
        else:
            fields_.append((f.name, kinds.get(str(f.type), Any), field(default=default)))
    return dataclasses.make_dataclass(name, fields_)


#: the web line (:class:`r2r_toolkit.plant.PlantParams`, the paper's Table 1 by default)
PlantSchema = schema_of(PlantParams, "PlantSchema", extra=[("name", str, "three_section")])
#: the reward weights (:class:`r2r_toolkit.task.RewardSpec`)
RewardSchema = schema_of(RewardSpec, "RewardSchema")
#: the MDP options (:class:`r2r_toolkit.task.TaskSpec`)
TaskSchema = schema_of(TaskSpec, "TaskSchema", nested={"reward": RewardSchema})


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


def learner_schema(options: type, name: str, target: Any = MISSING, algo_name: Any = MISSING,
                   label: Any = MISSING) -> type:
    """A Hydra schema of an ``algo`` node: ``_target_``, ``name`` and ``label``, then the fields and
    defaults of the options dataclass ``options`` (:mod:`r2r_toolkit.config.algos`, one place per default).

    ``MISSING`` (the default) leaves a header field to the ``conf/algo`` file that names the learner.
    """
    hints = get_type_hints(options)
    header = [("_target_", str, field(default=target)),  # the learner (validate + train)
              ("name", str, field(default=algo_name)),
              ("label", str, field(default=label))]  # how tables name this learner
    body = []
    for f in dataclasses.fields(options):
        default = (field(default=f.default) if f.default is not dataclasses.MISSING
                   else field(default_factory=f.default_factory))
        body.append((f.name, hints[f.name], default))
    return dataclasses.make_dataclass(name, header + body)


#: ``algo=sac``: Stable-Baselines3 SAC (:class:`~r2r_toolkit.config.algos.SB3SACOptions`); conf/algo/sac.yaml holds nothing
SacSchema = learner_schema(SB3SACOptions, "SacSchema", "r2r_toolkit.training.learners.SB3SAC", "sac", "sac")
#: ``algo=fast_sac`` and what extends it (:class:`~r2r_toolkit.config.algos.FastSACOptions`)
FastSacSchema = learner_schema(FastSACOptions, "FastSacSchema")
#: ``algo=ppo`` (:class:`~r2r_toolkit.config.algos.PPOOptions`)
PpoSchema = learner_schema(PPOOptions, "PpoSchema")
#: ``algo=mappo | ippo | isac | masac`` (:class:`~r2r_toolkit.config.algos.MARLOptions`)
MarlSchema = learner_schema(MARLOptions, "MarlSchema")
#: ``algo=apg`` (:class:`~r2r_toolkit.config.algos.APGOptions`)
ApgSchema = learner_schema(APGOptions, "ApgSchema")


def algo_defaults(options: type) -> dict:
    """The defaults of an options dataclass as a plain nested dict (e.g. to complete a saved run's
    ``algo`` node written before a field existed)."""
    return OmegaConf.to_container(OmegaConf.structured(options))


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
    # domain randomisation of the simulated line, {E|f_b|J: [low, high]} factors; null: the design line
    line_randomization: Optional[Dict[str, List[float]]] = None


def register() -> None:
    """Store the schemas as ``<group>/base_<group>`` (the learners': ``algo/base_<learner>``; ``algo/base_algo``
    is SB3 SAC's) so group files can extend them."""
    cs = ConfigStore.instance()
    cs.store(group="plant", name="base_plant", node=PlantSchema)
    cs.store(group="task", name="base_task", node=TaskSchema)
    cs.store(group="case", name="base_case", node=CaseSchema)
    cs.store(group="algo", name="base_algo", node=SacSchema)
    cs.store(group="algo", name="base_fast_sac", node=FastSacSchema)
    cs.store(group="algo", name="base_ppo", node=PpoSchema)
    cs.store(group="algo", name="base_marl", node=MarlSchema)
    cs.store(group="algo", name="base_apg", node=ApgSchema)
    cs.store(group="curriculum", name="base_curriculum", node=CurriculumSchema)
