"""Reference trajectories: fixed schedules (test cases) and sampling distributions (training).

A reference is a per-step schedule of tension references ``T_ref[k, i]`` [N] and inlet velocity
``v0[k]`` [m/s] for k = 0..K-1 (the value in force during control step k). The velocity
references follow from them through :func:`r2r_toolkit.plant.steady_state_velocity`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence, Union

import numpy as np

from r2r_toolkit.errors import ConfigError


class ReferenceConfigError(ConfigError):
    """A reference or distribution is out of its allowed range."""


@dataclass(frozen=True)
class ReferenceStep:
    """A step change of one reference.

    Parameters
    ----------
    time : float
        Time of the change [s] from the start of the episode.
    value : float
        New value: tension [N] for a section, or velocity [m/s] for ``target="v0"``.
    section : int
        1-based index of the section whose tension steps (ignored for ``target="v0"``).
    target : {"tension", "v0"}
        What steps.
    """

    time: float
    value: float
    section: int = 1
    target: str = "tension"


@dataclass(frozen=True)
class ReferenceSchedule:
    """A deterministic reference: initial values plus step changes (a test case's reference).

    Parameters
    ----------
    tension : float or sequence of float
        Initial tension reference per section [N] (a scalar applies to every section).
    v0 : float
        Initial inlet velocity [m/s].
    steps : sequence of ReferenceStep
        Changes during the episode.
    """

    tension: Union[float, Sequence[float]] = 30.0
    v0: float = 0.01
    steps: Sequence[ReferenceStep] = ()

    def initial_tension(self, n: int) -> np.ndarray:
        arr = np.asarray(self.tension, dtype=np.float64)
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise ReferenceConfigError(f"tension={np.ravel(arr).tolist()}: expected a scalar or {n} values (one per span)")
        return arr.copy()

    def validate(self, n: int, bounds: tuple[float, float]) -> None:
        """Raise :class:`ReferenceConfigError` if a value lies outside ``bounds`` [N]."""
        lo, hi = bounds
        values = list(self.initial_tension(n))
        for s in self.steps:
            if s.target not in ("tension", "v0"):
                raise ReferenceConfigError(f"steps.target={s.target!r}: must be 'tension' or 'v0'")
            if s.target == "tension":
                if not 1 <= s.section <= n:
                    raise ReferenceConfigError(f"steps.section={s.section}: must be in 1..{n}")
                values.append(s.value)
            elif s.value <= 0:
                raise ReferenceConfigError(f"steps.value={s.value}: an inlet velocity must be > 0")
            if s.time < 0:
                raise ReferenceConfigError(f"steps.time={s.time}: must be >= 0 s")
        for val in values:
            if not lo <= val <= hi:
                raise ReferenceConfigError(
                    f"tension reference {val} N is outside the tension bounds [{lo}, {hi}] N"
                )
        if self.v0 <= 0:
            raise ReferenceConfigError(f"v0={self.v0}: must be > 0 m/s")

    def build(self, n: int, n_steps: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(T_ref (K, N), v0 (K,))`` for ``n_steps`` control periods of ``dt`` [s]."""
        T = np.tile(self.initial_tension(n), (n_steps, 1))
        v0 = np.full(n_steps, float(self.v0))
        for s in sorted(self.steps, key=lambda s: s.time):
            k = int(round(s.time / dt))
            if s.target == "tension":
                T[k:, s.section - 1] = s.value
            else:
                v0[k:] = s.value
        return T, v0


@dataclass(frozen=True)
class ReferenceDistribution:
    """A sampling distribution of references, as the curricula hand to the env.

    Each episode draws every section's tension uniformly from ``tension_range`` and the inlet
    velocity from ``velocity_range``; with probability ``step_probability`` one uniformly
    chosen section then steps to a new uniform tension at a time drawn uniformly from
    ``step_time_range`` (a fraction of the episode).

    Parameters
    ----------
    tension_range : (float, float)
        [N].
    velocity_range : (float, float)
        Inlet velocity [m/s].
    step_probability : float
        In [0, 1].
    step_time_range : (float, float)
        Fractions of the episode in [0, 1].
    """

    tension_range: tuple[float, float] = (27.0, 33.0)
    velocity_range: tuple[float, float] = (0.0095, 0.0105)
    step_probability: float = 0.1
    step_time_range: tuple[float, float] = field(default=(0.1, 0.6))

    def validate(self, bounds: tuple[float, float]) -> None:
        """Raise :class:`ReferenceConfigError` naming the bad field."""
        import math

        for name in ("tension_range", "velocity_range", "step_time_range"):
            val = getattr(self, name)
            ok = isinstance(val, (tuple, list)) and len(val) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in val)
            if not ok:
                shown = list(val) if isinstance(val, (tuple, list)) else val
                raise ReferenceConfigError(f"{name}={shown}: must be two finite numbers [low, high]")
        if isinstance(self.step_probability, bool) or not isinstance(self.step_probability, (int, float)):
            raise ReferenceConfigError(f"step_probability={self.step_probability!r}: must be a number in [0, 1]")
        (tlo, thi), (vlo, vhi) = self.tension_range, self.velocity_range
        if not tlo <= thi:
            raise ReferenceConfigError(f"tension_range=[{tlo}, {thi}]: lower bound above upper")
        if tlo < bounds[0] or thi > bounds[1]:
            raise ReferenceConfigError(
                f"tension_range=[{tlo}, {thi}]: outside the tension bounds [{bounds[0]}, {bounds[1]}] N"
            )
        if not 0 < vlo <= vhi:
            raise ReferenceConfigError(f"velocity_range=[{vlo}, {vhi}]: need 0 < lower <= upper")
        if not 0.0 <= self.step_probability <= 1.0:
            raise ReferenceConfigError(f"step_probability={self.step_probability}: must be in [0, 1]")
        a, b = self.step_time_range
        if not 0.0 <= a <= b <= 1.0:
            raise ReferenceConfigError(f"step_time_range=[{a}, {b}]: need 0 <= lower <= upper <= 1")

    def sample(self, rng: np.random.Generator, n_envs: int, n: int, n_steps: int
               ) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``(T_ref (B, K, N), v0 (B, K))`` for ``n_envs`` episodes (vectorised)."""
        tlo, thi = self.tension_range
        vlo, vhi = self.velocity_range
        T0 = rng.uniform(tlo, thi, size=(n_envs, n))
        v0 = rng.uniform(vlo, vhi, size=n_envs)
        has_step = rng.random(n_envs) < self.step_probability
        section = rng.integers(0, n, size=n_envs)
        new_value = rng.uniform(tlo, thi, size=n_envs)
        a, b = self.step_time_range
        k_step = np.floor(rng.uniform(a, b, size=n_envs) * n_steps).astype(int)
        T = np.repeat(T0[:, None, :], n_steps, axis=1)
        k = np.arange(n_steps)[None, :]
        after = (k >= k_step[:, None]) & has_step[:, None]  # (B, K)
        col = np.zeros((n_envs, n), dtype=bool)
        col[np.arange(n_envs), section] = True
        mask = after[:, :, None] & col[:, None, :]
        T = np.where(mask, new_value[:, None, None], T)
        return T, np.repeat(v0[:, None], n_steps, axis=1)


Reference = Union[ReferenceSchedule, ReferenceDistribution]


def reference_from_dict(d: Mapping[str, Any]):
    """Build a reference from a plain mapping (as a Hydra case or a curriculum phase holds it).

    A mapping with ``tension_range`` is a :class:`ReferenceDistribution`; otherwise a
    :class:`ReferenceSchedule` with keys ``tension``, ``v0`` and ``steps`` (a list of mappings).
    """
    d = dict(d)
    if "tension_range" in d:
        allowed = {f.name for f in dataclasses.fields(ReferenceDistribution)}
        _refuse_unknown(d, allowed)
        return ReferenceDistribution(**{k: tuple(v) if isinstance(v, (list, tuple)) else v
                                        for k, v in d.items()})
    _refuse_unknown(d, {"tension", "v0", "steps"})
    steps = tuple(ReferenceStep(**dict(s)) for s in d.pop("steps", ()) or ())
    tension = d.pop("tension", 30.0)
    if isinstance(tension, (list, tuple)):
        tension = tuple(float(t) for t in tension)
    return ReferenceSchedule(tension=tension, v0=float(d.pop("v0", 0.01)), steps=steps)


def _refuse_unknown(given: Mapping[str, Any], allowed) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise TypeError(f"reference: unknown option {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
