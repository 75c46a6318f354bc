"""Equilibria of the web line: steady-state velocities and the feed-forward torque."""

from __future__ import annotations

import numpy as np

from r2r_toolkit.plant.params import PlantParams


def steady_state_velocity(params: PlantParams, T_ref: np.ndarray, v0: np.ndarray | float) -> np.ndarray:
    """Roller velocities that hold the tensions ``T_ref`` in equilibrium.

    Setting dT_i/dt = 0 in Eq. 1 gives v_i (EA - T_i) = v_{i-1} (EA - T_{i-1}) (mass
    continuity of the strained web), hence v_i = v_0 (EA - T_0) / (EA - T_i) with T_0 = T_in.

    Parameters
    ----------
    params : PlantParams
    T_ref : array (..., N)
        Tension references [N], each below EA.
    v0 : float or array (...)
        Inlet velocity [m/s].

    Returns
    -------
    array (..., N)
        Steady-state velocities [m/s].
    """
    T_ref = np.asarray(T_ref, dtype=np.float64)
    v0 = np.asarray(v0, dtype=np.float64)
    EA = params.EA
    return v0[..., None] * (EA - params.T_in) / (EA - T_ref)


def feedforward_torque(params: PlantParams, T_ref: np.ndarray, v_ref: np.ndarray) -> np.ndarray:
    """Torques that hold the equilibrium ``(T_ref, v_ref)``: dv_i/dt = 0 in Eq. 2.

    u_i = f_i v_i / R_i - R_i (T_{i+1} - T_i), with T_{N+1} = T_out.

    Parameters
    ----------
    T_ref, v_ref : array (..., N)
        Equilibrium tensions [N] and velocities [m/s] (see :func:`steady_state_velocity`).

    Returns
    -------
    array (..., N)
        Feed-forward torques [N m].
    """
    a = params.arrays()
    T_ref = np.asarray(T_ref, dtype=np.float64)
    T_out = np.full(T_ref.shape[:-1] + (1,), params.T_out)
    T_next = np.concatenate([T_ref[..., 1:], T_out], axis=-1)
    return a.f_b * np.asarray(v_ref) / a.R - a.R * (T_next - T_ref)


def equilibrium(params: PlantParams, T_ref, v0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T, v, u_ff)`` at the equilibrium of tension references ``T_ref`` and inlet ``v0``."""
    T = np.asarray(T_ref, dtype=np.float64)
    v = steady_state_velocity(params, T, v0)
    return T, v, feedforward_torque(params, T, v)
