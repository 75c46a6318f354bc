"""Analytic linearisation of Eqs. 1-2 about an operating point.

The state is ordered ``x = [T_1..T_N, v_1..v_N]`` (2N), the input ``u = [u_1..u_N]`` and the
exogenous inlet velocity ``v_0`` enters through ``E``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2r_toolkit.plant.params import PlantParams
from r2r_toolkit.plant.steady_state import equilibrium


@dataclass(frozen=True)
class LinearModel:
    """``dx/dt = A dx + B du + E dv0`` (continuous) or ``x+ = Ad x + Bd u + Ed v0`` (discrete).

    Attributes
    ----------
    A : (2N, 2N), B : (2N, N), E : (2N, 1)
        Model matrices.
    dt : float or None
        Sampling period [s] for a discrete model, ``None`` for a continuous one.
    x_op, u_op : arrays
        Operating point (state of length 2N, torques of length N) and ``v0_op`` its inlet speed.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    x_op: np.ndarray
    u_op: np.ndarray
    v0_op: float
    dt: float | None = None


def linearize(params: PlantParams, T_op, v_op, v0_op: float, u_op=None) -> LinearModel:
    """Jacobians of Eqs. 1-2 at ``(T_op, v_op, v0_op)`` (1-D arrays of length N).

    Returns
    -------
    LinearModel
        The continuous-time model (``dt=None``).
    """
    n = params.n_sections
    a = params.arrays()
    T = np.asarray(T_op, dtype=np.float64).reshape(n)
    v = np.asarray(v_op, dtype=np.float64).reshape(n)
    EA, L = a.EA, a.L
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, n))
    E = np.zeros((2 * n, 1))
    for i in range(n):
        A[i, i] = -v[i] / L[i]                       # dTdot_i / dT_i
        A[i, n + i] = (EA - T[i]) / L[i]             # dTdot_i / dv_i
        if i > 0:
            A[i, i - 1] = v[i - 1] / L[i]            # dTdot_i / dT_{i-1}
            A[i, n + i - 1] = -(EA - T[i - 1]) / L[i]  # dTdot_i / dv_{i-1}
        else:
            E[0, 0] = -(EA - params.T_in) / L[0]     # dTdot_1 / dv_0
        A[n + i, i] = -a.R[i] ** 2 / a.J[i]           # dvdot_i / dT_i
        if i < n - 1:
            A[n + i, i + 1] = a.R[i] ** 2 / a.J[i]    # dvdot_i / dT_{i+1}
        A[n + i, n + i] = -a.f_b[i] / a.J[i]
        B[n + i, i] = a.R[i] / a.J[i]
    u = np.zeros(n) if u_op is None else np.asarray(u_op, dtype=np.float64).reshape(n)
    return LinearModel(A, B, E, np.concatenate([T, v]), u, float(v0_op))


def linearize_at_reference(params: PlantParams, T_ref, v0: float) -> LinearModel:
    """Continuous model at the equilibrium of tension references ``T_ref`` and inlet ``v0``."""
    T, v, u = equilibrium(params, np.asarray(T_ref, dtype=np.float64), v0)
    return linearize(params, T, v, v0, u)


def discretize(model: LinearModel, dt: float, method: str = "euler") -> LinearModel:
    """Discrete pair of a continuous model.

    Parameters
    ----------
    method : {"euler", "zoh"}
        ``euler``: Ad = I + dt A, Bd = dt B (matches the paper's Euler plant exactly);
        ``zoh``: exact zero-order-hold discretisation via the matrix exponential.
    """
    if model.dt is not None:
        raise ValueError("model is already discrete")
    nx = model.A.shape[0]
    if method == "euler":
        Ad = np.eye(nx) + dt * model.A
        Bd, Ed = dt * model.B, dt * model.E
    elif method == "zoh":
        from scipy.linalg import expm

        nu = model.B.shape[1] + 1
        M = np.zeros((nx + nu, nx + nu))
        M[:nx, :nx] = model.A
        M[:nx, nx:] = np.hstack([model.B, model.E])
        Phi = expm(M * dt)
        Ad, BE = Phi[:nx, :nx], Phi[:nx, nx:]
        Bd, Ed = BE[:, :-1], BE[:, -1:]
    else:
        raise ValueError(f"method={method!r}: must be 'euler' or 'zoh'")
    return LinearModel(Ad, Bd, Ed, model.x_op, model.u_op, model.v0_op, dt)


def controllability_rank(model: LinearModel) -> int:
    """Rank of the controllability matrix [B, AB, ..., A^{n-1} B]."""
    nx = model.A.shape[0]
    blocks = [model.B]
    for _ in range(nx - 1):
        blocks.append(model.A @ blocks[-1])
    return int(np.linalg.matrix_rank(np.hstack(blocks)))
