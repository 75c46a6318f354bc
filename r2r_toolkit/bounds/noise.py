"""The tracking error no controller can avoid under the env's process noise.

The noise w_k (normalised, std sigma, drawn per step and roller, independent of everything the
controller has seen) enters after the EMA filter: torque_k = u_ff + u_scale (a~_k + w_k). With
the Euler plant, T_{k+2} depends on w_k through v_{k+1} only, and *exactly affinely*:

    T_{i,k+2} = m_{i,k} + dt^2 u_scale [ (EA - T_{i,k+1}) R_i / (L_i J_i) w_{i,k}
                                        - (EA - T_{i-1,k+1}) R_{i-1} / (L_i J_{i-1}) w_{i-1,k} ]

where m_{i,k} and T_{k+1} are fixed by what happened up to step k (the action a_{k+1}, chosen
after w_k is seen, acts on v_{k+2} and T_{k+3} only). For any m and Z ~ N(0, s^2),
E|m + Z| >= E|Z| = s sqrt(2/pi) and E (m + Z)^2 >= s^2. Hence, for every causal controller,
every sample after the first carries at least that error. The coefficient uses EA - T: the
rigorous bound takes T at the upper hard limit (the episode ends above it); the value at the
reference is the same to first order in the tension error. Likewise v_{i,k+1} carries
dt u_scale R_i / J_i w_{i,k} exactly, which bounds the velocity MAE and RMSE.
"""

from __future__ import annotations

import numpy as np

from r2r_toolkit.plant import PlantParams, discretize, equilibrium, linearize
from r2r_toolkit.task import TaskSpec


def noise_gain(plant: PlantParams, task: TaskSpec, T_ref, v0: float, T_eval=None) -> np.ndarray:
    """Std [N] of the unavoidable part of each span's tension error, per unit noise std.

    Parameters
    ----------
    T_ref : array (N,)
        Reference tensions [N] (sets the operating velocities).
    v0 : float
        Inlet velocity [m/s].
    T_eval : array (N,), optional
        Tensions at which EA - T is evaluated (default ``T_ref``).

    Returns
    -------
    array (N,)
        ||row_i of (Ad Bd) u_scale|| over the tension rows (Euler discretisation).
    """
    T, v, u = equilibrium(plant, np.asarray(T_ref, float), v0)
    Te = T if T_eval is None else np.broadcast_to(np.asarray(T_eval, float), T.shape)
    d = discretize(linearize(plant, Te, v, v0, u), plant.dt, "euler")
    n = plant.n_sections
    G = (d.A @ d.B)[:n] * task.u_scale
    return np.linalg.norm(G, axis=1)


def noise_floor(plant: PlantParams, task: TaskSpec, T_ref, v0: float, n_steps: int) -> dict:
    """Least expected tension MAE and root-mean-square error [N] of any causal controller.

    The metrics average over the ``n_steps`` samples after each step; the first carries no noise.
    ``tension_rmse`` bounds the root of the expected mean square (an episode's RMSE over
    1500 samples concentrates around it).
    """
    sigma = task.noise_std
    frac = max(n_steps - 1, 0) / n_steps
    out = {}
    for label, T_eval in (("at_hard_limit", task.tension_hard_limits[1]), ("at_reference", None)):
        s = sigma * noise_gain(plant, task, T_ref, v0, T_eval)
        out[label] = {
            "tension_mae": float(frac * np.mean(s) * np.sqrt(2.0 / np.pi)),
            "tension_rmse": float(np.sqrt(frac * np.mean(s**2))),
            "per_section_std": s.tolist(),
        }
    a = plant.arrays()
    sv = sigma * plant.dt * task.u_scale * a.R / a.J
    out["velocity_mae"] = float(np.mean(sv) * np.sqrt(2.0 / np.pi))
    out["velocity_rmse"] = float(np.sqrt(np.mean(sv**2)))
    return out
