"""A base controller under the learned residual: ``algo.base=pi`` puts each roller's learned
action on top of its decentralised PI loop (``conf/controller/pi.yaml``), so the residual starts
from the decentralised baseline instead of the feed-forward (residual policy learning: Johannink
et al. 2019, Silver et al. 2018). Both parts are local to the roller: the PI reads the roller's
upstream-span tension error and its speed error, the residual its 12 local features.

:class:`PIBase` is :class:`~r2r_toolkit.controllers.pi.PIController` in torch for a batch of
lines (the same law and clamping anti-windup, from the local observation); :class:`BasedLines`
wraps a batch of lines so that a learner's action is the residual and the line receives
``clip(a_PI + residual, -1, 1)``.
"""

from __future__ import annotations

from typing import Any

import torch

from r2r_toolkit.controllers.marl import TENSION_ERRORS, VELOCITY_ERROR

BASES = ("feedforward", "pi")
OWN_ERROR = TENSION_ERRORS[1]  # the roller's upstream span (span i for roller i): the PI's pairing


def pi_gains() -> dict:
    """``conf/controller/pi.yaml``'s gains (kp, ki, kv, anti_windup): the tuned decentralised PI."""
    from r2r_toolkit.controllers.factory import controller_yaml

    node = controller_yaml("pi")
    return {k: (str(node[k]) if k == "anti_windup" else float(node[k])) for k in ("kp", "ki", "kv", "anti_windup")}


class PIBase:
    """Decentralised PI loops of B lines of N rollers, driven by local observations (torch).

    Parameters
    ----------
    gains : dict
        ``kp``, ``ki``, ``kv``, ``anti_windup`` as :class:`~r2r_toolkit.controllers.pi.PIController`.
    error_gain : float
        The task's ``error_gain`` (the local errors are ``error_gain (ref - x) / range``).
    dt : float
        Control period [s].
    """

    def __init__(self, gains: dict, error_gain: float, dt: float, lines: int, n: int) -> None:
        self.kp, self.ki, self.kv = float(gains["kp"]), float(gains["ki"]), float(gains["kv"])
        self.clamping = gains["anti_windup"] == "clamping"
        self.g, self.dt = float(error_gain), float(dt)
        self.s = torch.zeros(lines, n, dtype=torch.float64)

    def act(self, local: torch.Tensor) -> torch.Tensor:
        """The PI actions (B, N) of local observations (B, N, 12); advances the integrators."""
        e = local[..., OWN_ERROR].double() / self.g            # (T_ref - T) / T_range
        ev = -local[..., VELOCITY_ERROR].double() / self.g     # (v - v_ref) / v_range
        u = self.kp * e + self.ki * self.s - self.kv * ev
        a = u.clamp(-1.0, 1.0)
        grow = torch.ones_like(e, dtype=torch.bool)
        if self.clamping:
            grow = ~((a != u) & (torch.sign(e) == torch.sign(u)))
        self.s = self.s + torch.where(grow, self.dt * e, torch.zeros_like(e))
        return a.float()

    def reset(self, mask: torch.Tensor) -> None:
        self.s[mask] = 0.0


class BasedLines:
    """A batch of lines whose action is a residual on a :class:`PIBase` (the lines' interface)."""

    def __init__(self, lines: Any, base: PIBase) -> None:
        self.lines, self.base = lines, base
        self.n, self.num_lines = lines.n, lines.num_lines

    @property
    def rng(self):
        return self.lines.rng

    @rng.setter
    def rng(self, value) -> None:
        self.lines.rng = value

    def observe(self):
        return self.lines.observe()

    def set_reference(self, reference: Any) -> None:
        self.lines.set_reference(reference)

    def step(self, residual: torch.Tensor):
        local, _ = self.lines.observe()
        a = (self.base.act(local) + residual).clamp(-1.0, 1.0)
        step = self.lines.step(a)
        self.base.reset(step.terminated | step.truncated)
        return step

    def state_dict(self) -> dict:
        return {"lines": self.lines.state_dict(), "pi_state": self.base.s.clone()}

    def load_state_dict(self, d: dict) -> None:
        self.lines.load_state_dict(d["lines"])
        self.base.s = d["pi_state"].clone()
