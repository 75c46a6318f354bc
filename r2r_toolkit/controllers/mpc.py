"""Linear MPC: a 10-step QP on the LQR's design model, solved in well under a control period.

The QP (in the scaled deviation coordinates of :mod:`r2r_toolkit.controllers.lqr`)::

    min  sum_{k=1}^{H-1} (z_k - d_k)' Q (z_k - d_k) + sum_{k<H} a_k' R a_k + (z_H - d_H)' P (z_H - d_H)
    s.t. z_0 = z(obs),  z_{k+1} = A z_k + B a_k + c_k,  -1 <= a_k <= 1,
         T_lo <= T_ref + T_range x_T,k <= T_hi   (k = 1..H, optional tension bounds)

P is the Riccati solution of the same (A, B, Q, R), so with no bound active the first move is
exactly the LQR's -K z_0. The raw action a is bounded (the env rejects |a| > 1); when the EMA is
modelled, the filtered action a~ is a convex combination of raw actions and so stays in [-1, 1]
as well. c and d are zero unless ``preview`` is on: then the known reference schedule enters the
horizon (:func:`~r2r_toolkit.controllers.mpc_qp.preview_offsets`).

:class:`MPCController` (``controller=mpc``) solves it condensed
(:class:`~r2r_toolkit.controllers.mpc_qp.CondensedQP`): the unconstrained optimum first, which is
the QP's solution whenever it meets every constraint; else the KKT system on the previous
step's active set, accepted when its optimality conditions hold; else Clarabel's own API with the
matrices built once per design model and only the vectors updated, its answer refined on its
active set to the exact optimum. :class:`~r2r_toolkit.controllers.mpc_cvxpy.CvxpyMPCController`
(``controller=mpc_cvxpy``) states the same QP in cvxpy, the reference the tests compare with. A
solve that fails falls back to the LQR action for that step and is counted.
"""

from __future__ import annotations

import time

import numpy as np

from r2r_toolkit.controllers.lqr import DesignModel, LQRController
from r2r_toolkit.controllers.mpc_qp import CondensedQP, KnownSchedule, preview_offsets
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


class MPCBase(LQRController):
    """What both MPC implementations share: options, preview, fallback and solve-time stats.

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    horizon : int
        Prediction horizon H in control steps (10 = 0.1 s, the paper's).
    tension_bounds : (float, float) or None
        Bounds [N] on the predicted tensions; ``None`` disables them.
    preview : bool
        Use the known reference schedule over the horizon (recipe changes known in advance).
    q_tension, q_velocity, r, augment_ema, integral, q_integral, q_filter, design_point, design_tension, design_v0
        Design model and weights (see :class:`r2r_toolkit.controllers.lqr.LQRController`).
    """

    name = "mpc"

    def __init__(self, plant: PlantParams, spec: TaskSpec, horizon: int = 10,
                 tension_bounds: tuple[float, float] | None = (10.0, 50.0), preview: bool = False,
                 q_tension: float = 1.0, q_velocity: float = 1.0, r: float = 1.0, augment_ema: bool = True,
                 integral: bool = False, q_integral: float = 0.0, q_filter: float = 0.0,
                 design_point: str = "reference", design_tension: float = 30.0, design_v0: float = 0.01,
                 name: str | None = None) -> None:
        if not isinstance(horizon, (int, np.integer)) or int(horizon) < 1:
            raise ValueError(f"controller.horizon={horizon}: must be an integer >= 1")
        if tension_bounds is not None:
            tension_bounds = tuple(float(b) for b in tension_bounds)
            if len(tension_bounds) != 2 or not tension_bounds[0] < tension_bounds[1] or not np.all(
                    np.isfinite(tension_bounds)):
                raise ValueError(f"controller.tension_bounds={list(tension_bounds)}: need finite [lower, upper], "
                                 "lower < upper")
        if preview and integral:
            raise ValueError("controller.preview=true: not available with integral=true (the integrators "
                             "track the current reference only)")
        self.horizon = int(horizon)
        self.tension_bounds = tension_bounds
        self._solvers: dict[int, tuple] = {}
        self.preview = bool(preview)
        self.schedule: KnownSchedule | None = None
        super().__init__(plant, spec, q_tension, q_velocity, r, augment_ema, integral, q_integral, q_filter,
                         design_point=design_point, design_tension=design_tension, design_v0=design_v0,
                         name=name or self.name)
        self.uses_schedule = self.preview

    def build_solver(self, model: DesignModel):
        """The solver of one design model (built once, kept with it)."""
        raise NotImplementedError

    def solver_for(self, model: DesignModel):
        """:meth:`build_solver` of ``model``, cached while the design is (one per reference met)."""
        entry = self._solvers.get(id(model))
        if entry is None:
            if len(self._solvers) > self.MAX_DESIGNS:
                self._solvers.clear()
            entry = self._solvers[id(model)] = (model, self.build_solver(model))  # the model kept: its id stays unique
        return entry[1]

    def reset(self) -> None:
        super().reset()
        self.solve_times: list[float] = []
        self.fallbacks = 0
        self.shortcuts = 0

    def set_schedule(self, schedule: KnownSchedule) -> None:
        self.schedule = schedule

    def offsets(self, model: DesignModel, progress: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Preview offsets c, d (H, nz) at the step of ``progress``; ``(None, None)`` without preview."""
        if not self.preview:
            return None, None
        if self.schedule is None:
            raise RuntimeError(f"controller {self.name}: preview=true needs the episode's reference schedule "
                               "(the evaluation harness hands it over at every reset)")
        k = int(round(progress * self.spec.max_steps))
        return preview_offsets(model, self.schedule, k, self.horizon, self.spec.T_range, self.spec.v_range)

    def stats(self) -> dict:
        t = np.asarray(self.solve_times)
        return {
            "solves": int(t.size), "fallbacks": int(self.fallbacks), "unconstrained": int(self.shortcuts),
            "redesigns": int(self.redesigns),
            "solve_time_median_s": float(np.median(t)) if t.size else float("nan"),
            "solve_time_p95_s": float(np.percentile(t, 95)) if t.size else float("nan"),
            "solve_time_max_s": float(t.max()) if t.size else float("nan"),
        }


class MPCController(MPCBase):
    """The MPC QP solved condensed, with the exact unconstrained shortcut (see the module docstring).

    ``solve_times`` hold the whole act() per step (decode, design look-up, QP), in seconds.
    """

    def stats(self) -> dict:
        out = super().stats()
        qps = [qp for _, qp in self._solvers.values()]
        out["warm_active_set"] = int(sum(q.warm_hits for q in qps))
        out["unpolished"] = int(sum(q.unpolished for q in qps))
        return out

    def reset(self) -> None:
        super().reset()
        for _, q in self._solvers.values():
            q.warm_hits = q.unpolished = 0

    def build_solver(self, model: DesignModel) -> CondensedQP:
        return CondensedQP(model, self.horizon, self.spec.T_range, self.tension_bounds)

    def act(self, obs: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        d = self.decode(obs)
        m = self.model_for(d)
        qp = self.solver_for(m)
        z = self.state(obs, d)
        c, dd = self.offsets(m, d.progress)
        free = qp.free_response(z, c)
        U = qp.unconstrained(free, dd)
        if qp.feasible(U, free, d.T_ref):
            self.shortcuts += 1
            a = U[:self.n]
        else:
            try:
                U = qp.solve(free, dd, d.T_ref)
            except Exception:  # any solver failure: fall back, never crash the rollout
                U = None
            if U is None:
                self.fallbacks += 1
                a = -m.K @ z
            else:
                a = U[:self.n]
        self.solve_times.append(time.perf_counter() - t0)
        return np.clip(a, -1.0, 1.0)
