"""Cases whose simulated line differs from the design line, and unmeasured load torques.

A case's ``line.scale`` multiplies parameters of the *simulated* line; the controllers, their
design models and the env's feed-forward torque keep the design line (``plant``). A case's
``disturbance`` adds load torques the controllers do not measure. Both are seeded like every
case: the noise sequences are those of the same case seed, whatever the controller.

The web is one material, so E and A (hence EA) are line-wide scalars in this plant; R, J, f_b
(per roller) and L (per span) take a factor per element.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from r2r_toolkit.errors import ConfigError
from r2r_toolkit.plant import PlantParams

#: plant fields a case may scale, and whether they take one factor per element
SCALABLE = {"E": False, "A": False, "R": True, "J": True, "f_b": True, "L": True}


class CaseLineError(ConfigError):
    """A ``case.line`` or ``case.disturbance`` entry is not allowed (one-line message)."""


def simulated_line(design: PlantParams, scale: Mapping[str, Any] | None) -> PlantParams:
    """The line a case simulates: ``design`` with its parameters multiplied by ``scale``.

    Parameters
    ----------
    design : PlantParams
        The line the controllers are designed for.
    scale : mapping of field -> factor
        Factors (> 0) for ``E``, ``A`` (scalars) and ``R``, ``J``, ``f_b``, ``L`` (a scalar or one
        per element); None or empty: the design line itself.
    """
    if not scale:
        return design
    n = design.n_sections
    changes = {}
    for key, factor in scale.items():
        if key not in SCALABLE:
            raise CaseLineError(f"case.line.scale.{key}: not a scalable parameter; allowed: {', '.join(SCALABLE)}")
        try:
            f = np.asarray(factor, dtype=np.float64)
        except (TypeError, ValueError):
            raise CaseLineError(f"case.line.scale.{key}={factor!r}: expected a number or a list of numbers") from None
        if f.ndim > 0 and not SCALABLE[key]:
            raise CaseLineError(f"case.line.scale.{key}={f.tolist()}: one factor for the whole line (the web is one material)")
        if f.ndim > 0 and f.shape != (n,):
            raise CaseLineError(f"case.line.scale.{key}={f.tolist()}: expected a scalar or {n} factors")
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise CaseLineError(f"case.line.scale.{key}={np.ravel(f).tolist()}: every factor must be a finite number > 0")
        base = getattr(design.arrays(), key) if SCALABLE[key] else getattr(design, key)
        value = np.asarray(base) * f
        changes[key] = value.tolist() if value.ndim else float(value)
    return design.with_updates(**changes)


def disturbance_torque(items: Sequence[Mapping[str, Any]] | None, n: int, max_steps: int, dt: float) -> np.ndarray | None:
    """Load torques (max_steps, N) [N m] from ``case.disturbance`` entries; None when there are none.

    Each entry: ``roller`` (1-based), ``torque`` [N m] (added to the roller's drive torque; negative
    brakes it), ``time`` [s] it starts, ``duration`` [s] (null: to the end of the episode).
    """
    if not items:
        return None
    out = np.zeros((max_steps, n))
    for j, it in enumerate(items):
        it = dict(it)
        unknown = set(it) - {"roller", "torque", "time", "duration"}
        if unknown:
            raise CaseLineError(f"case.disturbance.{j}.{sorted(unknown)[0]}: unknown key; allowed: roller, torque, time, duration")
        roller = it.get("roller")
        if not isinstance(roller, (int, np.integer)) or not 1 <= int(roller) <= n:
            raise CaseLineError(f"case.disturbance.{j}.roller={roller!r}: must be an integer in 1..{n}")
        vals = {}
        for key, default in (("torque", None), ("time", 0.0), ("duration", None)):
            v = it.get(key, default)
            if v is None and key == "torque":
                raise CaseLineError(f"case.disturbance.{j}.torque: missing (N m)")
            if v is not None:
                try:
                    v = float(v)
                except (TypeError, ValueError):
                    raise CaseLineError(f"case.disturbance.{j}.{key}={v!r}: expected a number") from None
                if not np.isfinite(v) or (key == "time" and v < 0) or (key == "duration" and v <= 0):
                    allowed = {"torque": "finite", "time": "finite and >= 0 s", "duration": "finite and > 0 s"}[key]
                    raise CaseLineError(f"case.disturbance.{j}.{key}={v}: must be {allowed}")
            vals[key] = v
        k0 = int(round(vals["time"] / dt))
        k1 = max_steps if vals["duration"] is None else min(max_steps, k0 + int(round(vals["duration"] / dt)))
        out[k0:k1, int(roller) - 1] += vals["torque"]
    return out
