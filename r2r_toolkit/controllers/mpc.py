"""Linear MPC: a 10-step QP on the LQR's design model, solved with Clarabel every control step.

The QP (in the scaled deviation coordinates of :mod:`r2r_toolkit.controllers.lqr`)::

    min  sum_{k<H} z_k' Q z_k + a_k' R a_k + z_H' P z_H
    s.t. z_0 = z(obs),  z_{k+1} = A z_k + B a_k,  -1 <= a_k <= 1,
         T_lo <= T_ref + T_range x_T,k <= T_hi   (k = 1..H, optional tension bounds)

P is the Riccati solution of the same (A, B, Q, R), so with no bound active the first move is
exactly the LQR's -K z_0. The raw action a is bounded (the env rejects |a| > 1); when the EMA is
modelled, the filtered action a~ is a convex combination of raw actions and so stays in [-1, 1]
as well. The problem is built once with ``cp.Parameter`` s for z_0 and the tension reference, so
it is DPP and canonicalised once; each step only updates the parameter values. A solve that
fails or is not optimal falls back to the LQR action for that step and is counted.
"""

from __future__ import annotations

import time

import numpy as np

from r2r_toolkit.controllers.lqr import LQRController
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


def _sqrt_psd(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.clip(w, 0.0, None))).T


class MPCController(LQRController):
    """Receding-horizon QP (see the module docstring).

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    horizon : int
        Prediction horizon H in control steps (10 = 0.1 s, the paper's).
    tension_bounds : (float, float) or None
        Bounds [N] on the predicted tensions; ``None`` disables them.
    q_tension, q_velocity, r, augment_ema, integral, q_integral, q_filter
        Design model and weights (see :func:`r2r_toolkit.controllers.lqr.design`).
    solver : str
        cvxpy solver name (``CLARABEL``).
    """

    name = "mpc"

    def __init__(self, plant: PlantParams, spec: TaskSpec, horizon: int = 10,
                 tension_bounds: tuple[float, float] | None = (10.0, 50.0), q_tension: float = 1.0,
                 q_velocity: float = 1.0, r: float = 1.0, augment_ema: bool = True, integral: bool = False,
                 q_integral: float = 0.0, q_filter: float = 0.0, solver: str = "CLARABEL",
                 name: str | None = None) -> None:
        super().__init__(plant, spec, q_tension, q_velocity, r, augment_ema, integral, q_integral, q_filter,
                         name=name or "mpc")
        if int(horizon) < 1:
            raise ValueError(f"controller.horizon={horizon}: must be >= 1")
        if tension_bounds is not None:
            tension_bounds = tuple(float(b) for b in tension_bounds)
            if len(tension_bounds) != 2 or not tension_bounds[0] < tension_bounds[1]:
                raise ValueError(f"controller.tension_bounds={list(tension_bounds)}: need [lower, upper], lower < upper")
        self.horizon = int(horizon)
        self.tension_bounds = tension_bounds
        self.solver = str(solver).upper()
        import cvxpy as cp

        if self.solver not in cp.installed_solvers():
            raise ValueError(f"controller.solver={solver!r}: not installed; installed: {', '.join(cp.installed_solvers())}")
        self._build()
        self.solve_times: list[float] = []
        self.fallbacks = 0

    def _build(self) -> None:
        import cvxpy as cp

        m, H, n = self.model, self.horizon, self.n
        nz = m.A.shape[0]
        self.z0 = cp.Parameter(nz, name="z0")
        self.T_ref = cp.Parameter(n, name="T_ref")
        Z = cp.Variable((nz, H + 1), name="z")
        U = cp.Variable((n, H), name="a")
        Qh, Rh, Ph = _sqrt_psd(m.Q), _sqrt_psd(m.R), _sqrt_psd(m.P)
        cost = cp.sum_squares(Qh @ Z[:, :H]) + cp.sum_squares(Rh @ U) + cp.sum_squares(Ph @ Z[:, H])
        cons = [Z[:, 0] == self.z0, Z[:, 1:] == m.A @ Z[:, :H] + m.B @ U, U <= 1.0, U >= -1.0]
        if self.tension_bounds is not None:
            lo, hi = self.tension_bounds
            T_pred = self.spec.T_range * Z[:n, 1:]
            ref = cp.reshape(self.T_ref, (n, 1), order="F") @ np.ones((1, H))
            cons += [ref + T_pred >= lo, ref + T_pred <= hi]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("MPC problem is not DPP")
        self._U = U

    def reset(self) -> None:
        super().reset()
        self.solve_times = []
        self.fallbacks = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        import cvxpy as cp

        z = self.state(obs)
        self.z0.value = z
        self.T_ref.value = self.decode(obs).T_ref
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=getattr(cp, self.solver), warm_start=True)
            ok = self.problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self._U.value is not None
        except Exception:  # any solver failure: fall back, never crash the rollout
            ok = False
        self.solve_times.append(time.perf_counter() - t0)
        if not ok:
            self.fallbacks += 1
            return np.clip(-self.model.K @ z, -1.0, 1.0)
        return np.clip(np.asarray(self._U.value[:, 0]).reshape(self.n), -1.0, 1.0)

    def stats(self) -> dict:
        t = np.asarray(self.solve_times)
        return {
            "solves": int(t.size), "fallbacks": int(self.fallbacks),
            "solve_time_median_s": float(np.median(t)) if t.size else float("nan"),
            "solve_time_p95_s": float(np.percentile(t, 95)) if t.size else float("nan"),
            "solve_time_max_s": float(t.max()) if t.size else float("nan"),
        }
