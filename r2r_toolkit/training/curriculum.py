"""Curricula as data, and the SB3 callback that switches the env's reference distribution.

A curriculum is an ordered list of phases; phase i holds while the training progress
``p = timestep / total_timesteps`` is below its ``end`` (the last phase ends at 1). The paper's
three-phase curriculum (Sec. 2.5) switches at p = 0.4 and p = 0.8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

from r2r_toolkit.errors import ConfigError
from r2r_toolkit.task import ReferenceConfigError, ReferenceDistribution


class CurriculumError(ConfigError):
    """A curriculum is malformed; the message is one line naming field and value."""


@dataclass(frozen=True)
class Phase:
    """One phase of a curriculum.

    Parameters
    ----------
    end : float
        Training progress in (0, 1] at which the phase ends.
    reference : ReferenceDistribution
        References drawn at every episode reset during the phase.
    """

    end: float
    reference: ReferenceDistribution


#: line parameters a curriculum may randomise, and whether each takes one factor per roller (the web is
#: one material: E is line-wide, as in the mismatch cases)
RANDOMISABLE = {"E": False, "f_b": True, "J": True}


@dataclass(frozen=True)
class LineRandomization:
    """Domain randomisation of the simulated line: at every training-episode reset, each factor
    is drawn uniformly from its range (one per roller for ``f_b`` and ``J``, one for the line for
    ``E``) and multiplies the design line's parameter. The controllers' observations, the reward
    and the feed-forward torque keep the design line (as in the mismatch cases).

    Parameters
    ----------
    ranges : tuple of (field, (low, high))
        Factor ranges, each ``0 < low <= high``; fields from :data:`RANDOMISABLE`.
    """

    ranges: tuple[tuple[str, tuple[float, float]], ...]

    def validate(self) -> None:
        for key, (lo, hi) in self.ranges:
            if key not in RANDOMISABLE:
                raise CurriculumError(f"curriculum.line_randomization.{key}: not randomisable; "
                                      f"allowed: {', '.join(RANDOMISABLE)}")
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise CurriculumError(f"curriculum.line_randomization.{key}=[{lo}, {hi}]: "
                                      "need finite factors 0 < low <= high")

    def sample(self, rng: Any, n: int) -> dict[str, Any]:
        """One draw: ``{field: factor or [factor per roller]}``, a ``case.line.scale``."""
        out: dict[str, Any] = {}
        for key, (lo, hi) in self.ranges:
            out[key] = rng.uniform(lo, hi, n).tolist() if RANDOMISABLE[key] else float(rng.uniform(lo, hi))
        return out


@dataclass(frozen=True)
class Curriculum:
    """Phases switched by training progress.

    Parameters
    ----------
    name : str
    phases : sequence of Phase
        Ends strictly increasing, the last equal to 1.
    line : LineRandomization or None
        Randomise the simulated line at every training episode (all phases); None: the design line.
    """

    name: str
    phases: tuple[Phase, ...]
    line: Optional[LineRandomization] = None

    def validate(self, tension_bounds: tuple[float, float]) -> None:
        """Raise :class:`CurriculumError` for bad ends or a distribution outside ``tension_bounds`` [N]."""
        if not self.phases:
            raise CurriculumError("curriculum.phases=[]: need at least one phase")
        prev = 0.0
        for i, ph in enumerate(self.phases):
            if not prev < ph.end <= 1.0:
                raise CurriculumError(
                    f"curriculum.phases[{i}].end={ph.end}: ends must increase strictly within (0, 1]"
                    f" (previous end {prev})")
            prev = ph.end
            try:
                ph.reference.validate(tension_bounds)
            except ReferenceConfigError as err:
                raise CurriculumError(f"curriculum.phases[{i}].{err}") from None
        if self.line is not None:
            self.line.validate()
        if abs(self.phases[-1].end - 1.0) > 1e-12:
            raise CurriculumError(f"curriculum.phases[{len(self.phases) - 1}].end={self.phases[-1].end}: "
                                  "the last phase must end at 1.0")

    def phase_index(self, progress: float) -> int:
        """Index of the phase in force at training progress ``progress`` (a fraction)."""
        for i, ph in enumerate(self.phases):
            if progress < ph.end:
                return i
        return len(self.phases) - 1

    def boundaries(self, total_timesteps: int) -> list[int]:
        """Timesteps at which phases 2.. start, for ``total_timesteps`` env steps."""
        return [int(round(ph.end * total_timesteps)) for ph in self.phases[:-1]]


def curriculum_from_cfg(cfg: Any, tension_bounds: Optional[tuple[float, float]] = None) -> Curriculum:
    """Build (and, given ``tension_bounds``, validate) a :class:`Curriculum` from a config node."""
    from r2r_toolkit.config import to_plain

    d = to_plain(cfg)
    phases = []
    for i, p in enumerate(d.get("phases") or []):
        p = dict(p)
        try:
            end = float(p.pop("end"))
            ref = ReferenceDistribution(**{k: tuple(float(x) for x in v) if isinstance(v, (list, tuple)) else v
                                           for k, v in p.items()})
        except (KeyError, TypeError) as err:
            raise CurriculumError(f"curriculum.phases[{i}]: {err}") from None
        phases.append(Phase(end=end, reference=ref))
    line = None
    rand = d.get("line_randomization")
    if rand:
        if not isinstance(rand, dict):
            raise CurriculumError(f"curriculum.line_randomization={rand!r}: expected a mapping field -> [low, high]")
        ranges = []
        for key, r in rand.items():
            try:
                lo, hi = (float(x) for x in r)
            except (TypeError, ValueError):
                raise CurriculumError(f"curriculum.line_randomization.{key}={r!r}: expected [low, high]") from None
            ranges.append((str(key), (lo, hi)))
        line = LineRandomization(tuple(ranges))
    cur = Curriculum(name=str(d.get("name", "curriculum")), phases=tuple(phases), line=line)
    if tension_bounds is not None:
        cur.validate(tension_bounds)
    return cur


def describe_phase(ph: Phase) -> str:
    """A short text of a phase's distribution, for logs."""
    r = ph.reference
    return (f"T {r.tension_range[0]:g}-{r.tension_range[1]:g} N, v0 {r.velocity_range[0]:g}-"
            f"{r.velocity_range[1]:g} m/s, p_step {r.step_probability:g}")


def make_curriculum_callback(curriculum: Curriculum, total_timesteps: int,
                             eval_envs: Sequence[Any] = (), verbose: int = 1):
    """The SB3 callback that hands each new phase's distribution to the env(s).

    Parameters
    ----------
    curriculum : Curriculum
    total_timesteps : int
        The run's total (progress is relative to it, also after a resume).
    eval_envs : sequence of VecEnv
        Further vectorised envs (evaluation) that follow the same phase.
    verbose : int
        Print the switches when > 0.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumCallback(BaseCallback):
        """Switch the reference distribution when training progress crosses a phase end."""

        def __init__(self) -> None:
            super().__init__(verbose)
            self.curriculum = curriculum
            self.total_timesteps = int(total_timesteps)
            self.eval_envs = list(eval_envs)
            self.phase: int = -1
            self.switches: list[tuple[int, int]] = []  # (timestep, new phase)

        def progress(self) -> float:
            return self.num_timesteps / self.total_timesteps

        def apply(self, index: int) -> None:
            ph = self.curriculum.phases[index]
            self.training_env.env_method("set_reference", ph.reference)
            for env in self.eval_envs:
                env.env_method("set_reference", ph.reference)
            if self.phase >= 0:
                self.switches.append((self.num_timesteps, index + 1))  # 1-based phase
            self.phase = index
            self.logger.record("curriculum/phase", index + 1)
            if self.verbose:
                print(f"[curriculum] step {self.num_timesteps}: phase {index + 1}/"
                      f"{len(self.curriculum.phases)} ({describe_phase(ph)})", flush=True)

        def _on_training_start(self) -> None:
            self.phase = -1
            self.apply(self.curriculum.phase_index(self.progress()))

        def _on_step(self) -> bool:
            index = self.curriculum.phase_index(self.progress())
            if index != self.phase:
                self.apply(index)
            return True

    return CurriculumCallback()


def require_design_line(cfg: Any, learner: str) -> None:
    """Refuse ``curriculum.line_randomization`` for a learner whose envs simulate the design line only."""
    cur = cfg.get("curriculum") if hasattr(cfg, "get") else None
    if cur is not None and cur.get("line_randomization"):
        raise CurriculumError(f"curriculum.line_randomization: not supported by {learner}; "
                              "use algo=residual_sac or algo=fast_sac")


def curriculum_phases(cfg: Any, spec: Any) -> list:
    """(end, reference) of each phase of the config's ``curriculum`` ([] without one).

    Parameters
    ----------
    cfg : mapping
        A training config (``curriculum`` may be absent or None).
    spec : TaskSpec
        Its task (the curriculum's tension ranges are checked against the reward's bounds).
    """
    if "curriculum" not in cfg or cfg["curriculum"] is None:
        return []
    cur = curriculum_from_cfg(cfg["curriculum"], spec.reward.tension_bounds)
    return [(ph.end, ph.reference) for ph in cur.phases]
