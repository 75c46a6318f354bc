"""Batched dynamics of the web line (the paper's Eqs. 1-2), one core for every caller.

State is the pair ``(T, v)`` of shape ``(B, N)``: the tension T_i of span i [N] and the surface
velocity v_i of roller i [m/s]. The inlet (unwinder) velocity v_0 has shape ``(B,)`` and the
motor torques u have shape ``(B, N)`` [N m]. Span i lies between roller i-1 and roller i, so

    dT_i/dt = EA/L_i (v_i - v_{i-1}) + (v_{i-1} T_{i-1} - v_i T_i) / L_i
    dv_i/dt = R_i^2/J_i (T_{i+1} - T_i) - f_i/J_i v_i + R_i/J_i u_i

with T_0 = ``T_in`` and T_{N+1} = ``T_out``. The same functions accept numpy arrays or torch
tensors (the batched torch env calls them with tensors): the array namespace is taken from
the state, and no per-environment Python loop appears anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from r2r_toolkit.plant.params import PlantParams


@dataclass(frozen=True)
class Coefficients:
    """Coefficients of Eqs. 1-2 in one array namespace, each of shape ``(N,)``."""

    EA_over_L: Any  # EA / L_i            [N/m]
    inv_L: Any  # 1 / L_i                  [1/m]
    R2_over_J: Any  # R_i^2 / J_i          [m^2/(kg m^2)]
    f_over_J: Any  # f_i / J_i             [1/s]
    R_over_J: Any  # R_i / J_i             [1/(kg m)]
    T_in: float
    T_out: float


def coefficients(params: PlantParams, like: Any = None) -> Coefficients:
    """Pre-compute the coefficients of Eqs. 1-2.

    Parameters
    ----------
    params : PlantParams
        The line.
    like : numpy.ndarray or torch.Tensor, optional
        When a torch tensor, the coefficients are tensors of its dtype and device.
    """
    a = params.arrays()
    values = {
        "EA_over_L": a.EA / a.L,
        "inv_L": 1.0 / a.L,
        "R2_over_J": a.R**2 / a.J,
        "f_over_J": a.f_b / a.J,
        "R_over_J": a.R / a.J,
    }
    if like is not None and not isinstance(like, np.ndarray):
        import torch

        values = {k: torch.as_tensor(v, dtype=like.dtype, device=like.device) for k, v in values.items()}
    return Coefficients(T_in=params.T_in, T_out=params.T_out, **values)


def _cat(parts: list, like: Any) -> Any:
    if isinstance(like, np.ndarray):
        return np.concatenate(parts, axis=-1)
    import torch

    return torch.cat(parts, dim=-1)


def _column(value: float, like: Any) -> Any:
    """A ``(B, 1)`` column filled with ``value``, in the namespace of ``like``."""
    col = like[..., :1] * 0.0
    return col + value


def derivatives(T: Any, v: Any, v0: Any, u: Any, c: Coefficients) -> tuple[Any, Any]:
    """Right-hand side of Eqs. 1-2.

    Parameters
    ----------
    T, v : array (B, N)
        Span tensions [N] and roller velocities [m/s].
    v0 : array (B,)
        Inlet velocity [m/s].
    u : array (B, N)
        Motor torques [N m].
    c : Coefficients
        From :func:`coefficients`.

    Returns
    -------
    dT, dv : array (B, N)
        Time derivatives [N/s] and [m/s^2].
    """
    v_prev = _cat([v0[..., None], v[..., :-1]], v)
    T_prev = _cat([_column(c.T_in, T), T[..., :-1]], T)
    T_next = _cat([T[..., 1:], _column(c.T_out, T)], T)
    dT = c.EA_over_L * (v - v_prev) + c.inv_L * (v_prev * T_prev - v * T)
    dv = c.R2_over_J * (T_next - T) - c.f_over_J * v + c.R_over_J * u
    return dT, dv


def step(T: Any, v: Any, v0: Any, u: Any, c: Coefficients, dt: float,
         integrator: str = "euler", substeps: int = 1) -> tuple[Any, Any]:
    """Advance the state by one control period ``dt`` [s] under zero-order-hold torque.

    Parameters
    ----------
    T, v, v0, u, c
        As in :func:`derivatives`.
    dt : float
        Control period [s].
    integrator : {"euler", "rk4"}
        Explicit Euler (the paper's) or classical fourth-order Runge-Kutta.
    substeps : int
        Equal substeps per period.
    """
    h = dt / substeps
    for _ in range(substeps):
        if integrator == "euler":
            dT, dv = derivatives(T, v, v0, u, c)
            T, v = T + h * dT, v + h * dv
        elif integrator == "rk4":
            k1T, k1v = derivatives(T, v, v0, u, c)
            k2T, k2v = derivatives(T + 0.5 * h * k1T, v + 0.5 * h * k1v, v0, u, c)
            k3T, k3v = derivatives(T + 0.5 * h * k2T, v + 0.5 * h * k2v, v0, u, c)
            k4T, k4v = derivatives(T + h * k3T, v + h * k3v, v0, u, c)
            T = T + (h / 6.0) * (k1T + 2 * k2T + 2 * k3T + k4T)
            v = v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)
        else:
            raise ValueError(f"integrator={integrator!r}: must be 'euler' or 'rk4'")
    return T, v


class Plant:
    """The web line bound to its parameters: a thin, stateless facade over :func:`step`.

    Parameters
    ----------
    params : PlantParams
        The line. The numpy coefficients are computed once here.
    """

    def __init__(self, params: PlantParams) -> None:
        self.params = params
        self.n = params.n_sections
        self._c = coefficients(params)

    def derivatives(self, T, v, v0, u):
        """Eqs. 1-2 for numpy arrays of shape (B, N) (v0 of shape (B,))."""
        return derivatives(T, v, v0, u, self._c)

    def step(self, T, v, v0, u):
        """One control period with the configured integrator and substeps."""
        p = self.params
        return step(T, v, v0, u, self._c, p.dt, p.integrator, p.substeps)
