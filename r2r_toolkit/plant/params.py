"""Physical parameters of an N-section web line.

The defaults are the paper's Table 1 (three-section laboratory line). Every per-roller or
per-span quantity may be given as a scalar (uniform line) or as a length-N sequence
(non-uniform line); :meth:`PlantParams.arrays` broadcasts them to shape ``(N,)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence, Union

import numpy as np

from r2r_toolkit.errors import ConfigError

Scalar = Union[float, int]
PerElement = Union[Scalar, Sequence[float], np.ndarray]

INTEGRATORS = ("euler", "rk4")


class PlantConfigError(ConfigError):
    """A plant parameter is out of its allowed range (message names field and value)."""


def _as_array(name: str, value: PerElement, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise PlantConfigError(
            f"{name}={np.atleast_1d(arr).tolist()}: expected a scalar or {n} values (one per "
            f"{'span' if name == 'L' else 'roller'})"
        )
    return arr.copy()


@dataclass(frozen=True)
class PlantArrays:
    """Per-element parameter arrays, each of shape ``(N,)`` (float64, SI units)."""

    EA: float
    R: np.ndarray
    J: np.ndarray
    f_b: np.ndarray
    L: np.ndarray


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the web line of the paper's Eqs. 1-2.

    Parameters
    ----------
    n_sections : int
        Number of driven rollers N (equal to the number of spans), N >= 1.
    E : float
        Young's modulus of the web [Pa]. Default 200 MPa.
    A : float
        Cross-sectional area of the web [m^2]. Default 1.2e-5 m^2 (so EA = 2400 N).
    R : float or sequence of float
        Roller radius [m], per roller. Default 0.04 m.
    J : float or sequence of float
        Roller inertia [kg m^2], per roller. Default 0.95 kg m^2.
    f_b : float or sequence of float
        Viscous bearing/motor friction [N m s/rad], per roller. Default 10.
    L : float or sequence of float
        Span length [m], per span. Default 1.0 m.
    dt : float
        Control period [s]. Default 0.01 s.
    T_in : float
        Tension entering span 1 from the unwinder side, T_0 [N]. The paper leaves it
        implicit; default 0 (an unwinder that feeds slack web), which with the transport term
        of Eq. 1 gives the paper's ~0.0101 m/s steady-state velocity at 30 N.
    T_out : float
        Tension beyond the last roller, T_{N+1} [N] (rewinder side). Default 0: the last roller
        alone holds span N, so its feed-forward torque carries R * T_N extra.
    integrator : {"euler", "rk4"}
        Integration scheme over one control period (zero-order-hold torque). The paper uses
        explicit Euler.
    substeps : int
        Integration substeps per control period (>= 1).
    """

    n_sections: int = 3
    E: float = 200e6
    A: float = 1.2e-5
    R: PerElement = 0.04
    J: PerElement = 0.95
    f_b: PerElement = 10.0
    L: PerElement = 1.0
    dt: float = 0.01
    T_in: float = 0.0
    T_out: float = 0.0
    integrator: str = "euler"
    substeps: int = 1
    _arrays: PlantArrays = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.n_sections
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise PlantConfigError(f"n_sections={n!r}: must be an integer >= 1")
        for name in ("E", "A", "dt"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise PlantConfigError(f"{name}={value!r}: must be a finite number > 0")
        if self.integrator not in INTEGRATORS:
            raise PlantConfigError(
                f"integrator={self.integrator!r}: must be one of {', '.join(INTEGRATORS)}"
            )
        if not isinstance(self.substeps, (int, np.integer)) or self.substeps < 1:
            raise PlantConfigError(f"substeps={self.substeps!r}: must be an integer >= 1")
        arrays = {}
        for name in ("R", "J", "f_b", "L"):
            arr = _as_array(name, getattr(self, name), n)
            lower_ok = arr >= 0 if name == "f_b" else arr > 0
            if not np.all(np.isfinite(arr)) or not np.all(lower_ok):
                allowed = ">= 0" if name == "f_b" else "> 0"
                raise PlantConfigError(f"{name}={getattr(self, name)!r}: every value must be {allowed}")
            arrays[name] = arr
        EA = float(self.E * self.A)
        for name in ("T_in", "T_out"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0 or value >= EA:
                raise PlantConfigError(f"{name}={value!r}: must be in [0, EA={EA:g}) N")
        object.__setattr__(self, "_arrays", PlantArrays(EA=EA, **arrays))

    @property
    def EA(self) -> float:
        """Web stiffness E*A [N]."""
        return self._arrays.EA

    def arrays(self) -> PlantArrays:
        """Per-element parameters broadcast to shape ``(N,)``."""
        return self._arrays

    def with_updates(self, **changes) -> PlantParams:
        """Return a copy with some fields replaced (validated again)."""
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "_arrays"}
        fields.update(changes)
        return PlantParams(**fields)
