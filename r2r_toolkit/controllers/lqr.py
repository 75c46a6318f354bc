"""Discrete-time LQR in deviation coordinates around the current reference's equilibrium.

Design model
------------
The plant is linearised at an operating point and discretised with explicit Euler, as the
simulator integrates. ``design_point="reference"`` (the default) linearises at the equilibrium of
the reference in force (read from the observation; one design per distinct reference, cached, so
a reference change re-designs once); ``design_point="nominal"`` keeps one design at
``design_tension`` on every span and inlet ``design_v0`` whatever the reference. The state is
scaled like the observation, ``x = [(T - T_ref) / T_range, (v - v_ref) / v_range]``, so the
weights are dimensionless. The input is the normalised residual a (the env adds the feed-forward
torque of the current reference): torque = u_ff + u_scale * a~ with the EMA filter
a~_t = beta a_t + (1 - beta) a~_{t-1}.

* ``augment_ema=False``: the filter is ignored, x+ = A x + B u_scale a.
* ``augment_ema=True``: the state holds a~_{t-1} (read from the observation), and
  x+ = A x + B u_scale (beta a + (1 - beta) a~_{t-1}), a~+ = beta a + (1 - beta) a~_{t-1}.
* ``integral=True`` adds one integrator per span, s+ = s + dt (T - T_ref) / T_range (reset when
  the reference of that span changes), for offset-free tracking when the model is wrong. Because
  the env's feed-forward torque is the exact nonlinear equilibrium torque of the current
  reference, the integral-free law already has zero steady-state error on the nominal plant.

The cost is sum_k x_k' Q x_k + a_k' R a_k, Q = diag(q_tension I, q_velocity I, q_integral I,
q_filter I), R = r I, solved with :func:`scipy.linalg.solve_discrete_are`; the action is
clip(-K z, -1, 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.plant import PlantParams, discretize, linearize
from r2r_toolkit.plant.steady_state import steady_state_velocity
from r2r_toolkit.task import TaskSpec


@dataclass(frozen=True)
class DesignModel:
    """The (possibly augmented) discrete model the LQR and MPC are designed on.

    Attributes
    ----------
    A : (nz, nz), B : (nz, N)
        z+ = A z + B a with z = [x_scaled (2N), integrators (N if integral), a~_{t-1} (N if ema)].
    Q : (nz, nz), R : (N, N)
        Stage cost weights.
    S : (nz, N) or None
        Cross weight (stage cost z'Qz + 2 z'S a + a'Ra); zero for the diagonal weights.
    P : (nz, nz)
        Riccati solution (terminal cost of the MPC).
    K : (N, nz)
        LQR gain, a = -K z.
    B_torque : (2N, N), E_inlet : (2N,)
        Scaled effect on the physical block of z of one step with 1 N m more torque per roller,
        and with 1 m/s more inlet speed (for a known reference schedule, see the MPC's preview).
    T_op, v_op : (N,)
        The linearisation point [N], [m/s].
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K: np.ndarray
    n: int
    integral: bool
    augment_ema: bool
    B_torque: np.ndarray
    E_inlet: np.ndarray
    T_op: np.ndarray
    v_op: np.ndarray
    S: np.ndarray | None = None


def _check_weight(name: str, value: float, positive: bool = False) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0 or (positive and value == 0):
        raise ValueError(f"controller.{name}={value}: must be {'> 0' if positive else '>= 0'}")
    return value


def design(plant: PlantParams, spec: TaskSpec, q_tension: float = 1.0, q_velocity: float = 1.0,
           r: float = 1.0, augment_ema: bool = False, integral: bool = False, q_integral: float = 0.0,
           q_filter: float = 0.0, design_tension: float = 30.0, design_v0: float = 0.01,
           T_op: np.ndarray | None = None, v_op: np.ndarray | None = None, cost: str = "weights"
           ) -> DesignModel:
    """Build the design model and solve the discrete algebraic Riccati equation.

    Parameters
    ----------
    plant, spec
        Line and task (u_scale, ema_beta, T_range, v_range, dt are used).
    q_tension, q_velocity, q_integral, q_filter : float
        Weights (>= 0) on the scaled tension and velocity deviations, the integrators and the
        filter state.
    r : float
        Weight (> 0) on the normalised residual action.
    augment_ema, integral : bool
        Model the EMA filter; add integral action.
    design_tension, design_v0 : float
        Linearisation point [N], [m/s] when ``T_op`` is None: that tension on every span at the
        equilibrium of inlet speed ``design_v0``.
    T_op, v_op : array (N,), optional
        Linearisation point given per span [N] and per roller [m/s] (an equilibrium).
    cost : {"weights", "reward"}
        ``"weights"``: the diagonal Q and R above. ``"reward"``: the quadratic terms of the env's
        reward (:func:`reward_weights`), which needs ``augment_ema=True`` and no integrators; the
        weights are then unused. On the linearised line with its Gaussian torque noise and full state,
        that design maximises the expected reward over every causal controller (certainty equivalence).
    """
    from scipy.linalg import solve_discrete_are

    q_tension, q_velocity = _check_weight("q_tension", q_tension), _check_weight("q_velocity", q_velocity)
    r = _check_weight("r", r, positive=True)
    q_integral, q_filter = _check_weight("q_integral", q_integral), _check_weight("q_filter", q_filter)
    if cost not in COSTS:
        raise ValueError(f"controller.cost={cost!r}: must be one of {', '.join(COSTS)}")
    if cost == "reward" and (not augment_ema or integral):
        raise ValueError(f"controller.cost=reward needs augment_ema=true and integral=false "
                         f"(got augment_ema={augment_ema}, integral={integral})")
    n = plant.n_sections
    if T_op is None:
        T_op = np.full(n, float(design_tension))
        v_op = steady_state_velocity(plant, T_op, float(design_v0))
    T_op, v_op = np.asarray(T_op, dtype=np.float64).reshape(n), np.asarray(v_op, dtype=np.float64).reshape(n)
    v0_op = float(v_op[0] * (plant.EA - T_op[0]) / (plant.EA - plant.T_in))  # mass continuity
    lin = discretize(linearize(plant, T_op, v_op, v0_op), plant.dt, "euler")
    S = np.diag(np.r_[np.full(n, 1.0 / spec.T_range), np.full(n, 1.0 / spec.v_range)])
    A = S @ lin.A @ np.linalg.inv(S)
    B_torque, E_inlet = S @ lin.B, (S @ lin.E).reshape(-1)
    B = B_torque * spec.u_scale
    q_diag = [np.full(n, q_tension), np.full(n, q_velocity)]
    if integral:
        nz = 3 * n
        Ai = np.zeros((nz, nz))
        Ai[:2 * n, :2 * n] = A
        Ai[2 * n:, :n] = plant.dt * np.eye(n)
        Ai[2 * n:, 2 * n:] = np.eye(n)
        A, B = Ai, np.vstack([B, np.zeros((n, n))])
        q_diag.append(np.full(n, q_integral))
    if augment_ema:
        beta = spec.ema_beta
        nx = A.shape[0]
        Aa = np.zeros((nx + n, nx + n))
        Aa[:nx, :nx] = A
        Aa[:nx, nx:] = B * (1.0 - beta)
        Aa[nx:, nx:] = (1.0 - beta) * np.eye(n)
        B = np.vstack([B * beta, beta * np.eye(n)])
        A = Aa
        q_diag.append(np.full(n, q_filter))
    if cost == "reward":
        Q, R, S = reward_weights(spec, A, B, n)
    else:
        Q, R, S = np.diag(np.concatenate(q_diag)), r * np.eye(n), np.zeros((A.shape[0], n))
    P = solve_discrete_are(A, B, Q, R, s=S)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
    return DesignModel(A, B, Q, R, P, K, n, bool(integral), bool(augment_ema), B_torque, E_inlet, T_op, v_op, S)


COSTS = ("weights", "reward")


def reward_state_weight(spec: TaskSpec, n: int) -> np.ndarray:
    """W_x (2N, 2N): the reward's weight on the scaled tension and velocity deviations of a step's
    resulting state (``scale w_T T_range^2 / N`` and ``scale w_v v_range^2 / N``: means over N spans)."""
    w = spec.reward
    return w.scale * np.diag(np.r_[np.full(n, w.w_T * spec.T_range**2 / n), np.full(n, w.w_v * spec.v_range**2 / n)])


def reward_weights(spec: TaskSpec, A: np.ndarray, B: np.ndarray, n: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quadratic terms of Eq. 4 as LQ weights on the EMA-augmented design model.

    The reward of step t is charged on the state it produces, x_{t+1} = F z_t + G a_t (+ noise),
    and on the filter output a~_t = (1 - beta) a~_{t-1} + beta a_t (``effort_signal="smoothed"``)
    or the raw action a_t (``"raw"``), so one stage costs ``z'Qz + 2 z'S a + a'Ra`` with

    * tension and velocity: ``scale w_T T_range^2 / N`` and ``scale w_v v_range^2 / N`` on x_{t+1}
      (the state is scaled by T_range and v_range, the reward takes means over the N spans);
    * effort ``scale w_c |u_t|^2`` and smoothness ``scale w_s |u_t - u_{t-1}|^2``.

    The success bonus and the hinge on the tension bounds are not quadratic; near an equilibrium
    inside the bounds they are constant, so this is the reward's exact local LQ form. The raw-action
    signal needs a_{t-1} in the state, which the design model holds only as a~_{t-1}; it is refused.

    Returns
    -------
    Q : (nz, nz), R : (N, N), S : (nz, N)
    """
    w = spec.reward
    if spec.reward.effort_signal != "smoothed":
        raise ValueError(f"reward.effort_signal={w.effort_signal!r}: controller.cost=reward needs 'smoothed'")
    nz = A.shape[0]
    F, G = A[: 2 * n], B[: 2 * n]  # x_{t+1} = F z + G a (noise aside)
    Wx = reward_state_weight(spec, n)
    H, Hu = A[nz - n:], B[nz - n:]  # a~_t = H z + Hu a
    E = np.zeros((n, nz))
    E[:, nz - n:] = np.eye(n)  # a~_{t-1} = E z
    D, Du = H - E, Hu  # a~_t - a~_{t-1} = D z + Du a
    Q = F.T @ Wx @ F + w.scale * (w.w_c * H.T @ H + w.w_s * D.T @ D)
    R = G.T @ Wx @ G + w.scale * (w.w_c * Hu.T @ Hu + w.w_s * Du.T @ Du)
    S = F.T @ Wx @ G + w.scale * (w.w_c * H.T @ Hu + w.w_s * D.T @ Du)
    return Q, R, S


DESIGN_POINTS = ("reference", "nominal")


def scaled_deviation(d, spec: TaskSpec) -> np.ndarray:
    """The design state's physical block ``[(T - T_ref) / T_range, (v - v_ref) / v_range]`` of a decoded
    observation (shape (2N,), or (B, 2N) for a decoded batch)."""
    return np.concatenate([(d.T - d.T_ref) / spec.T_range, (d.v - d.v_ref) / spec.v_range], axis=-1)


def reference_key(T_ref: np.ndarray, v_ref: np.ndarray) -> bytes:
    """The key of one reference's design (one design per distinct reference, rounded to 1e-9)."""
    return np.round(np.r_[T_ref, v_ref * 1e3], 9).tobytes()


class LQRController(Controller):
    """Discrete LQR on the linearisation at its design point (see the module docstring).

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    q_tension, q_velocity, r, augment_ema, integral, q_integral, q_filter, cost
        See :func:`design`.
    design_point : {"reference", "nominal"}
        Linearise at the reference in force (re-designed when it changes) or once at
        ``design_tension`` / ``design_v0``.
    design_tension, design_v0 : float
        The nominal design point [N], [m/s].
    """

    name = "lqr"
    #: designs kept per controller (one per distinct reference met)
    MAX_DESIGNS = 256

    def __init__(self, plant: PlantParams, spec: TaskSpec, q_tension: float = 1.0, q_velocity: float = 1.0,
                 r: float = 1.0, augment_ema: bool = False, integral: bool = False,
                 q_integral: float = 0.0, q_filter: float = 0.0, design_point: str = "reference",
                 design_tension: float = 30.0, design_v0: float = 0.01, cost: str = "weights",
                 name: str | None = None) -> None:
        super().__init__(plant, spec)
        if design_point not in DESIGN_POINTS:
            raise ValueError(f"controller.design_point={design_point!r}: must be one of {', '.join(DESIGN_POINTS)}")
        for key, val, lo in (("design_tension", design_tension, spec.tension_hard_limits[0]),
                             ("design_v0", design_v0, 0.0)):
            if not np.isfinite(float(val)) or float(val) <= lo:
                raise ValueError(f"controller.{key}={val}: must be a finite number > {lo:g}")
        self.design_point = design_point
        self._weights = dict(q_tension=q_tension, q_velocity=q_velocity, r=r, augment_ema=augment_ema,
                             integral=integral, q_integral=q_integral, q_filter=q_filter, cost=cost)
        self.nominal_model = design(plant, spec, **self._weights, design_tension=design_tension,
                                    design_v0=design_v0)
        self.model = self.nominal_model
        self._designs: dict[bytes, DesignModel] = {}
        self.redesigns = 0
        if name:
            self.name = name
        self.reset()

    def model_for(self, d) -> DesignModel:
        """The design model for decoded observation ``d`` (sets ``self.model``)."""
        if self.design_point == "nominal":
            return self.model
        key = reference_key(d.T_ref, d.v_ref)
        m = self._designs.get(key)
        if m is None:
            if len(self._designs) >= self.MAX_DESIGNS:
                self._designs.pop(next(iter(self._designs)))
            m = design(self.plant, self.spec, **self._weights, T_op=d.T_ref, v_op=d.v_ref)
            self._designs[key] = m
            self.redesigns += 1
        self.model = m
        return m

    def reset(self) -> None:
        self._s = np.zeros(self.n)
        self._last_ref: np.ndarray | None = None

    def state(self, obs: np.ndarray, d=None) -> np.ndarray:
        """The design state z of one observation (updates the integrators); ``d``: its decoding, if done."""
        d = self.decode(obs) if d is None else d
        x = scaled_deviation(d, self.spec)
        parts = [x]
        if self.model.integral:
            if self._last_ref is not None:
                self._s[np.abs(d.T_ref - self._last_ref) > 1e-9] = 0.0
            self._last_ref = d.T_ref.copy()
            parts.append(self._s.copy())
            self._s = self._s + self.plant.dt * x[: self.n]
        if self.model.augment_ema:
            parts.append(d.prev_action)
        return np.concatenate(parts)

    def act(self, obs: np.ndarray) -> np.ndarray:
        d = self.decode(obs)
        m = self.model_for(d)
        return np.clip(-m.K @ self.state(obs, d), -1.0, 1.0)
