"""Roll residual actions out on the nonlinear env and linearise the line about the result.

Successive linearisation: the bound problems are solved over the Jacobians of the exact
one-step map (:func:`r2r_toolkit.plant.Plant.step`) taken along a trajectory; the optimal
actions are rolled out on the nonlinear env with the noise off, and the line is linearised again
about the new trajectory until the optimum stops moving.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from r2r_toolkit.bounds.horizon import AffineHorizon
from r2r_toolkit.plant import Plant, PlantParams, discretize, linearize
from r2r_toolkit.task import LineTask, ReferenceSchedule, TaskSpec


@dataclass(frozen=True)
class Rollout:
    """A noise-free episode of the env under a fixed action sequence (arrays over K steps).

    Attributes
    ----------
    T, v : array (K + 1, N)
        Tensions [N] and velocities [m/s]; row 0 is the start, row k + 1 the state after step k.
    a, a_filt : array (K, N)
        Normalised actions and their EMA-filtered values.
    torque : array (K, N)
        Applied torques [N m].
    T_ref, v0, u_ff : arrays (K, N), (K,), (K, N)
        Reference in force during each step, inlet velocity [m/s], feed-forward torque [N m].
    terminated : bool
        Whether the env ended the episode early (the arrays are then NaN after the end).
    a_filt_init : array (N,)
        EMA state a~_{-1} at the start (0 in residual mode).
    v_ref : array (K, N)
        Velocity references [m/s].
    reward : array (K,)
        Env reward of each step.
    """

    T: np.ndarray
    v: np.ndarray
    a: np.ndarray
    a_filt: np.ndarray
    torque: np.ndarray
    T_ref: np.ndarray
    v0: np.ndarray
    u_ff: np.ndarray
    terminated: bool
    a_filt_init: np.ndarray
    v_ref: np.ndarray
    reward: np.ndarray


def noise_free(task: TaskSpec) -> TaskSpec:
    """The task with its process noise switched off."""
    return dataclasses.replace(task, noise_std=0.0)


def rollout(plant: PlantParams, task: TaskSpec, reference: ReferenceSchedule, actions: np.ndarray,
            noise: bool = False, seed: int = 0) -> Rollout:
    """Run ``actions`` (K, N) open loop through the env core (:class:`LineTask`).

    Parameters
    ----------
    noise : bool
        Keep the task's process noise (drawn from ``seed``); off by default.
    """
    spec = task if noise else noise_free(task)
    line = LineTask(plant, spec, reference, n_envs=1)
    line.reset(np.random.default_rng(seed))
    K, N = spec.max_steps, plant.n_sections
    acts = np.clip(np.asarray(actions, dtype=np.float64).reshape(K, N), -1.0, 1.0)
    T = np.full((K + 1, N), np.nan)
    v = np.full((K + 1, N), np.nan)
    af = np.full((K, N), np.nan)
    tq = np.full((K, N), np.nan)
    rw = np.full(K, np.nan)
    T[0], v[0] = line.T[0], line.v[0]
    a_filt_init = line.a_filt[0].copy()
    terminated = False
    for k in range(K):
        res = line.step(acts[k][None])
        T[k + 1], v[k + 1], af[k], tq[k] = line.T[0], line.v[0], line.a_filt[0], res.torque[0]
        rw[k] = res.reward[0]
        if res.terminated[0]:
            terminated = True
            break
    return Rollout(T, v, acts, af, tq, line.T_ref[0].copy(), line.v0[0].copy(), line.u_ff[0].copy(),
                   terminated, a_filt_init, line.v_ref[0].copy(), rw)


def _jacobians(plant: PlantParams, T: np.ndarray, v: np.ndarray, v0: np.ndarray, u: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of the one-step map at each of M points (T, v, u of shape (M, N), v0 (M,)).

    With the Euler integrator and one substep these are :func:`linearize` +
    :func:`discretize` (exact: the Euler map is bilinear). Otherwise central differences of
    :meth:`Plant.step`.
    """
    M, N = T.shape
    if plant.integrator == "euler" and plant.substeps == 1:
        A = np.empty((M, 2 * N, 2 * N))
        B = np.empty((M, 2 * N, N))
        for m in range(M):
            d = discretize(linearize(plant, T[m], v[m], float(v0[m])), plant.dt, "euler")
            A[m], B[m] = d.A, d.B
        return A, B
    p = Plant(plant)
    z = np.concatenate([T, v, u], axis=1)  # (M, 3N)
    nz = 3 * N
    h = np.maximum(1e-6, 1e-6 * np.abs(z)).mean(0)
    J = np.empty((M, 2 * N, nz))
    for j in range(nz):
        dz = np.zeros(nz)
        dz[j] = h[j]
        outs = []
        for s in (1.0, -1.0):
            zz = z + s * dz
            Tn, vn = p.step(zz[:, :N], zz[:, N:2 * N], v0, zz[:, 2 * N:])
            outs.append(np.concatenate([Tn, vn], axis=1))
        J[:, :, j] = (outs[0] - outs[1]) / (2 * h[j])
    return J[:, :, : 2 * N], J[:, :, 2 * N:]


def horizon_about(plant: PlantParams, task: TaskSpec, ro: Rollout, k0: int, free_from: int,
                  H: int | None = None) -> AffineHorizon:
    """Linearise the line about rollout ``ro`` over steps ``k0 .. k0 + H - 1``.

    Parameters
    ----------
    k0 : int
        First step of the horizon; its start state and EMA state are taken from ``ro``.
    free_from : int
        First step (absolute index) whose action is a decision variable; earlier steps of the
        horizon are held at a = 0 (the causal controller that has not yet seen the step).
    H : int, optional
        Length; default to the end of the episode.
    """
    K, N = ro.a.shape
    H = K - k0 if H is None else H
    ks = np.arange(k0, k0 + H)
    Tb, vb, ub = ro.T[ks], ro.v[ks], ro.torque[ks]
    A, B = _jacobians(plant, Tb, vb, ro.v0[ks], ub)
    Tn, vn = Plant(plant).step(Tb, vb, ro.v0[ks], ub)
    xb = np.concatenate([Tb, vb], axis=1)
    fx = np.concatenate([Tn, vn], axis=1)
    c = fx - np.einsum("kij,kj->ki", A, xb) - task.u_scale * np.einsum("kij,kj->ki", B, ro.a_filt[ks])
    a_filt0 = ro.a_filt[k0 - 1] if k0 > 0 else ro.a_filt_init
    return AffineHorizon(A=A, B=B, c=c, x0=xb[0], a_filt0=a_filt0, beta=task.ema_beta,
                         u_scale=task.u_scale, free=ks >= free_from)


def as_trajectories(ro: Rollout, dt: float, name: str = "bound"):
    """The rollout as one-episode :class:`r2r_toolkit.evaluation.rollout.Trajectories`."""
    from r2r_toolkit.evaluation.rollout import Trajectories

    K = ro.a.shape[0]
    steps = int(np.sum(np.isfinite(ro.reward)))
    return Trajectories(
        controller=name, dt=dt, T=ro.T[None], v=ro.v[None], T_ref=ro.T_ref[None], v_ref=ro.v_ref[None],
        action=ro.a[None], applied=ro.a_filt[None], torque=ro.torque[None], reward=ro.reward[None],
        length=np.array([steps]), terminated=np.array([ro.terminated]), act_time=np.zeros((1, K)),
        seeds=np.array([0]))


def measured(ro: Rollout, dt: float, stepped_section: int | None, windows: dict | None = None) -> dict:
    """The evaluation harness's metrics of a rollout (the definitions controllers are scored by)."""
    from r2r_toolkit.evaluation.metrics import episode_metrics

    return episode_metrics(as_trajectories(ro, dt), 0, stepped_section, windows)
