"""The MPC's QP stated in cvxpy (``controller=mpc_cvxpy``): the reference for the fast solver.

The same problem as :mod:`r2r_toolkit.controllers.mpc`, written with the states as variables
and the dynamics as equality constraints. It is built once per design model with
``cp.Parameter`` s for z_0, the tension reference and the preview offsets, so it is DPP and
canonicalised once; each step only updates the parameter values.
"""

from __future__ import annotations

import time

import numpy as np

from r2r_toolkit.controllers.lqr import DesignModel
from r2r_toolkit.controllers.mpc import MPCBase
from r2r_toolkit.controllers.mpc_qp import CLARABEL_TOLERANCES
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


def _sqrt_psd(M: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.clip(w, 0.0, None))).T


class _Problem:
    """One DPP problem for one design model."""

    def __init__(self, m: DesignModel, H: int, n: int, T_range: float, bounds) -> None:
        import cvxpy as cp

        nz = m.A.shape[0]
        self.z0 = cp.Parameter(nz, name="z0")
        self.T_ref = cp.Parameter(n, name="T_ref")
        self.c = cp.Parameter((nz, H), name="c")
        self.d = cp.Parameter((nz, H), name="d")
        self.Z = cp.Variable((nz, H + 1), name="z")
        self.U = cp.Variable((n, H), name="a")
        Qh, Rh, Ph = _sqrt_psd(m.Q), _sqrt_psd(m.R), _sqrt_psd(m.P)
        Z, U = self.Z, self.U
        cost = cp.sum_squares(Rh @ U) + cp.sum_squares(Ph @ (Z[:, H] - self.d[:, H - 1]))
        if H > 1:
            cost += cp.sum_squares(Qh @ (Z[:, 1:H] - self.d[:, :H - 1]))
        cons = [Z[:, 0] == self.z0, Z[:, 1:] == m.A @ Z[:, :H] + m.B @ U + self.c, U <= 1.0, U >= -1.0]
        self.m, self.H, self.n, self.T_range, self.bounds = m, H, n, T_range, bounds
        if bounds is not None:
            lo, hi = bounds
            T_pred = T_range * Z[:n, 1:]
            ref = cp.reshape(self.T_ref, (n, 1), order="F") @ np.ones((1, H))
            cons += [ref + T_pred >= lo, ref + T_pred <= hi]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("MPC problem is not DPP")
        self.c.value = np.zeros((nz, H))
        self.d.value = np.zeros((nz, H))
        self.cons = cons

    def polished(self) -> np.ndarray | None:
        """The exact optimum (N, H) on the active set of the solver's answer, from its duals.

        The KKT system of this (sparse) formulation, with the inequality constraints whose dual
        exceeds their slack as equalities; None unless its multipliers have the right sign and it
        is feasible. cvxpy's interior-point answer alone can be 1e-4 from it in action.
        """
        m, H, n = self.m, self.H, self.n
        nz = m.A.shape[0]
        nZ, nU = nz * (H + 1), n * H
        iz = lambda k: slice(k * nz, (k + 1) * nz)  # noqa: E731  (z_k in w = [z_0..z_H, a_0..a_{H-1}])
        ia = lambda k: slice(nZ + k * n, nZ + (k + 1) * n)  # noqa: E731
        Hs, f = np.zeros((nZ + nU, nZ + nU)), np.zeros(nZ + nU)
        d = self.d.value
        for k in range(1, H + 1):
            W = m.P if k == H else m.Q
            Hs[iz(k), iz(k)] = 2 * W
            f[iz(k)] = -2 * W @ d[:, k - 1]
        for k in range(H):
            Hs[ia(k), ia(k)] = 2 * m.R
        rows, rhs = [], []
        E0 = np.zeros((nz, nZ + nU))
        E0[:, iz(0)] = np.eye(nz)
        rows.append(E0), rhs.append(self.z0.value)
        for k in range(H):
            Ek = np.zeros((nz, nZ + nU))
            Ek[:, iz(k + 1)], Ek[:, iz(k)], Ek[:, ia(k)] = np.eye(nz), -m.A, -m.B
            rows.append(Ek), rhs.append(self.c.value[:, k])
        n_eq = sum(r.shape[0] for r in rows)
        w = np.r_[self.Z.value.T.reshape(-1), self.U.value.T.reshape(-1)]
        ineq = []  # (row, bound, dual) of every inequality, written g w <= b
        for sign, con in ((1.0, self.cons[2]), (-1.0, self.cons[3])):
            for k in range(H):
                for i in range(n):
                    g = np.zeros(nZ + nU)
                    g[nZ + k * n + i] = sign
                    ineq.append((g, 1.0, con.dual_value[i, k]))
        if self.bounds is not None:
            lo, hi = self.bounds
            for sign, bound, con in ((-1.0, lo, self.cons[4]), (1.0, hi, self.cons[5])):
                for k in range(H):
                    for i in range(n):
                        g = np.zeros(nZ + nU)
                        g[(k + 1) * nz + i] = sign * self.T_range
                        ineq.append((g, sign * (bound - self.T_ref.value[i]), con.dual_value[i, k]))
        act = [(g, b) for g, b, y in ineq if y > b - g @ w]
        for g, b in act:
            rows.append(g[None, :]), rhs.append(np.array([b]))
        Ae, be = np.vstack(rows), np.concatenate(rhs)
        N = nZ + nU
        kkt = np.zeros((N + Ae.shape[0], N + Ae.shape[0]))
        kkt[:N, :N], kkt[:N, N:], kkt[N:, :N] = Hs, Ae.T, Ae
        try:
            sol = np.linalg.solve(kkt, np.r_[-f, be])
        except np.linalg.LinAlgError:
            return None
        wp, lam = sol[:N], sol[N + n_eq:]
        if np.any(lam < -1e-9) or any(g @ wp > b + 1e-9 * (1.0 + abs(b)) for g, b, _ in ineq):
            return None
        return wp[nZ:].reshape(H, n).T


class CvxpyMPCController(MPCBase):
    """The MPC QP in cvxpy (see the module docstring).

    Parameters
    ----------
    solver : str
        cvxpy solver name (``CLARABEL``, with the tolerances of the fast solver).
    polish : bool
        Refine the solver's answer to the exact optimum on its active set (see :meth:`_Problem.polished`).
    **kwargs
        As :class:`~r2r_toolkit.controllers.mpc.MPCBase`.

    ``solve_times`` hold the cvxpy solve per step, in seconds.
    """

    name = "mpc_cvxpy"

    def __init__(self, plant: PlantParams, spec: TaskSpec, solver: str = "CLARABEL", polish: bool = True,
                 **kwargs) -> None:
        import cvxpy as cp

        self.polish = bool(polish)
        self.solver = str(solver).upper()
        if self.solver not in cp.installed_solvers():
            raise ValueError(f"controller.solver={solver!r}: not installed; installed: {', '.join(cp.installed_solvers())}")
        super().__init__(plant, spec, **kwargs)

    def build_solver(self, m: DesignModel) -> _Problem:
        return _Problem(m, self.horizon, self.n, self.spec.T_range, self.tension_bounds)

    def problem_for(self, m: DesignModel) -> _Problem:
        """The cvxpy problem of design model ``m``."""
        return self.solver_for(m)

    def reset(self) -> None:
        super().reset()
        self.unpolished = 0

    def stats(self) -> dict:
        return {**super().stats(), "unpolished": int(self.unpolished)}

    @property
    def problem(self):
        """The cvxpy problem of the current design model."""
        return self.problem_for(self.model).problem

    def act(self, obs: np.ndarray) -> np.ndarray:
        import cvxpy as cp

        d = self.decode(obs)
        m = self.model_for(d)
        p = self.problem_for(m)
        z = self.state(obs, d)
        p.z0.value = z
        p.T_ref.value = d.T_ref
        c, dd = self.offsets(m, d.progress)
        if c is not None:
            p.c.value, p.d.value = c.T, dd.T
        t0 = time.perf_counter()
        try:
            opts = CLARABEL_TOLERANCES if self.solver == "CLARABEL" else {}
            p.problem.solve(solver=getattr(cp, self.solver), warm_start=True, **opts)
            ok = p.problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and p.U.value is not None
        except Exception:  # any solver failure: fall back, never crash the rollout
            ok = False
        self.solve_times.append(time.perf_counter() - t0)
        if not ok:
            self.fallbacks += 1
            return np.clip(-m.K @ z, -1.0, 1.0)
        U = p.polished() if self.polish else None
        if U is None:
            self.unpolished += 1
            U = p.U.value
        return np.clip(np.asarray(U[:, 0]).reshape(self.n), -1.0, 1.0)
