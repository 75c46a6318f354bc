"""Decentralised PI tension loops, one per roller, with clamping anti-windup.

Pairing and sign
----------------
Span i lies between roller i-1 and roller i, and dT_i/dt = EA/L_i (v_i - v_{i-1}) + ... . More
torque on roller i speeds it up, which stretches span i (upstream of roller i: T_i rises) and
slackens span i+1 (downstream: T_{i+1} falls). Roller i therefore regulates span i, its upstream
span, with a positive gain: the only one-to-one pairing that covers every span (span 1 has no
other driven roller at its ends, and there is no span N+1 for the last roller), and the one whose
direct effect does not pass through another loop. The coupling into span i+1 is rejected by
roller i+1's own loop.

Law (normalised residual action, the env adds the feed-forward torque)::

    e_i = (T_ref,i - T_i) / T_range
    a_i = clip(kp e_i + ki s_i - kv (v_i - v_ref,i) / v_range, -1, 1)
    s_i <- s_i + dt e_i   unless a_i is saturated and e_i pushes it further (clamping)

The optional velocity term ``kv`` damps the roller (a local speed loop, as drives have).
"""

from __future__ import annotations

import numpy as np

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


class PIController(Controller):
    """Per-roller PI on the upstream span's tension (see the module docstring).

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    kp : float
        Proportional gain [normalised action per normalised tension error].
    ki : float
        Integral gain [1/s, same units].
    kv : float
        Velocity damping gain [normalised action per normalised velocity error].
    anti_windup : {"clamping", "none"}
    """

    name = "pi"

    def __init__(self, plant: PlantParams, spec: TaskSpec, kp: float = 1.0, ki: float = 1.0, kv: float = 0.0,
                 anti_windup: str = "clamping", name: str | None = None) -> None:
        super().__init__(plant, spec)
        for key, val in (("kp", kp), ("ki", ki), ("kv", kv)):
            if not np.isfinite(float(val)) or float(val) < 0:
                raise ValueError(f"controller.{key}={val}: must be >= 0")
        if anti_windup not in ("clamping", "none"):
            raise ValueError(f"controller.anti_windup={anti_windup!r}: must be 'clamping' or 'none'")
        self.kp, self.ki, self.kv = float(kp), float(ki), float(kv)
        self.anti_windup = anti_windup
        if name:
            self.name = name
        self.reset()

    def reset(self) -> None:
        self.s = np.zeros(self.n)
        self.saturated_steps = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        d = self.decode(obs)
        sp = self.spec
        e = (d.T_ref - d.T) / sp.T_range
        ev = (d.v - d.v_ref) / sp.v_range
        u = self.kp * e + self.ki * self.s - self.kv * ev
        a = np.clip(u, -1.0, 1.0)
        sat = a != u
        self.saturated_steps += int(sat.any())
        grow = np.ones(self.n, dtype=bool)
        if self.anti_windup == "clamping":
            grow = ~(sat & (np.sign(e) == np.sign(u)))
        self.s = self.s + np.where(grow, self.plant.dt * e, 0.0)
        return a

    def stats(self) -> dict:
        return {"saturated_steps": int(self.saturated_steps)}
