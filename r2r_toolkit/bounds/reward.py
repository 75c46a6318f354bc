"""The highest expected episode reward on a constant reference, and any linear law's expected reward.

Near an equilibrium inside the tension bounds the reward (Eq. 4) is a quadratic cost plus a success
bonus of at most ``scale * w_succ`` a step. On the Euler linearisation of the line, with the EMA
filter state in the model (:func:`r2r_toolkit.controllers.lqr.reward_weights`), the torque noise
Gaussian, white and entering after the filter, and the whole state observed, the law of least
expected cost over every causal controller is linear (the finite-horizon LQ regulator, certainty
equivalence), and its expected cost has a closed form:

    P_K = 0,  P_t = Q + A'P A - (S + A'P B)(R + B'P B)^-1 (S + A'P B)'
    E[cost] = sum_{t<K} sigma^2 tr(D'(P_{t+1} + W_x) D)        (from the equilibrium, a~ = 0)

with D the noise's input to the scaled state and W_x the reward's weight on it. Hence, for every
controller, expected episode reward <= K scale w_succ - E[cost] on the linearised line. The
nonlinear line differs at second order in the deviation (a few mN on a 30 N reference), so the
bound holds there to that order; it is an expectation, and a finite set of episodes scatters
around it by the sampling error of the noise.

:func:`linear_law_reward` gives the same expectation for a fixed linear law ``a = -K z`` (a
controller's linearisation), so two controllers can be compared without sampling error.
"""

from __future__ import annotations

import numpy as np

from r2r_toolkit.controllers.lqr import DesignModel, design, reward_state_weight, reward_weights
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.plant.steady_state import steady_state_velocity
from r2r_toolkit.task import TaskSpec
from r2r_toolkit.task.reward import max_return


def reward_design(plant: PlantParams, task: TaskSpec, T_ref, v0: float) -> DesignModel:
    """The reward-weighted LQ design at the equilibrium of ``T_ref`` [N] (N,) and inlet ``v0`` [m/s]."""
    T_ref = np.asarray(T_ref, dtype=np.float64).reshape(plant.n_sections)
    v_op = steady_state_velocity(plant, T_ref, float(v0))
    return design(plant, task, augment_ema=True, cost="reward", T_op=T_ref, v_op=v_op)


def _noise_input(m: DesignModel, task: TaskSpec) -> np.ndarray:
    """D (nz, N): one unit of noise per roller on the scaled state (it enters after the filter)."""
    D = np.zeros((m.A.shape[0], m.n))
    D[: 2 * m.n] = m.B_torque * task.u_scale
    return D


def _state_weight(m: DesignModel, task: TaskSpec) -> np.ndarray:
    """W_x on the full design state: the reward's tension and velocity weights, zero on a~."""
    W = np.zeros_like(m.A)
    W[:2 * m.n, :2 * m.n] = reward_state_weight(task, m.n)
    return W


def reward_bound(plant: PlantParams, task: TaskSpec, T_ref, v0: float, n_steps: int | None = None) -> dict:
    """The highest expected episode reward of any causal controller on a constant reference.

    Parameters
    ----------
    plant, task
        The line and the MDP (noise std ``task.noise_std`` on the normalised torque).
    T_ref : array (N,)
        Reference tensions [N].
    v0 : float
        Inlet velocity [m/s].
    n_steps : int, optional
        Episode length (default ``task.max_steps``).

    Returns
    -------
    dict
        ``episode_reward``: the bound (finite horizon, time-varying optimum); ``stationary_law_reward``:
        the expected reward of the stationary reward-weighted LQR over the same episode;
        ``expected_cost``: the optimum's expected cost.
    """
    m = reward_design(plant, task, T_ref, v0)
    K = int(task.max_steps if n_steps is None else n_steps)
    D, Wx = _noise_input(m, task), _state_weight(m, task)
    Q, R, S = reward_weights(task, m.A, m.B, m.n)
    A, B, s2 = m.A, m.B, task.noise_std**2
    P, cost = np.zeros_like(A), 0.0
    for _ in range(K):
        cost += s2 * float(np.trace(D.T @ (P + Wx) @ D))
        H = S + A.T @ P @ B
        P = Q + A.T @ P @ A - H @ np.linalg.solve(R + B.T @ P @ B, H.T)
        P = 0.5 * (P + P.T)
    bonus = max_return(task) * (K / task.max_steps)
    return {"episode_reward": bonus - cost, "expected_cost": cost,
            "stationary_law_reward": bonus - _law_cost(m, task, m.K, K),
            "n_steps": K, "noise_std": task.noise_std}


def linear_law_reward(plant: PlantParams, task: TaskSpec, K_law: np.ndarray, T_ref, v0: float,
                      n_steps: int | None = None) -> float:
    """Expected episode reward of ``a = -K_law z`` on the linearised line (every step a success).

    Parameters
    ----------
    K_law : array (N, 3N)
        Gain on the design state ``z = [(T - T_ref) / T_range, (v - v_ref) / v_range, a~_{t-1}]``.
    """
    m = reward_design(plant, task, T_ref, v0)
    K_law = np.asarray(K_law, dtype=np.float64)
    if K_law.shape != m.K.shape:
        raise ValueError(f"K_law shape {K_law.shape}: expected {m.K.shape}")
    steps = int(task.max_steps if n_steps is None else n_steps)
    return max_return(task) * (steps / task.max_steps) - _law_cost(m, task, K_law, steps)


def _law_cost(m: DesignModel, task: TaskSpec, K_law: np.ndarray, steps: int) -> float:
    """Expected quadratic cost of ``a = -K_law z`` over ``steps`` steps from the equilibrium."""
    D, Wx = _noise_input(m, task), _state_weight(m, task)
    Q, R, S = reward_weights(task, m.A, m.B, m.n)
    Acl = m.A - m.B @ K_law
    stage = Q - S @ K_law - K_law.T @ S.T + K_law.T @ R @ K_law
    noise = task.noise_std**2 * D @ D.T
    X, cost = np.zeros_like(m.A), 0.0  # covariance of z_t, from the equilibrium
    for _ in range(steps):
        cost += float(np.trace(stage @ X)) + task.noise_std**2 * float(np.trace(D.T @ Wx @ D))
        X = Acl @ X @ Acl.T + noise
    return cost
