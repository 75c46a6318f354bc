"""The MPC's quadratic programme in condensed form, and the preview of a known reference schedule.

Over a horizon of H steps, with the stacked inputs U = [a_0; ...; a_{H-1}] (N H) and the predicted
design states Z = [z_1; ...; z_H] (nz H)::

    Z = Phi z_0 + Gamma U + Lam c,       c = [c_0; ...; c_{H-1}]   (known offsets, zero without preview)
    J = (Z - d)' Qbar (Z - d) + U' Rbar U,   Qbar = diag(Q, ..., Q, P),  Rbar = diag(R, ..., R)
    s.t. -1 <= U <= 1,   lo <= T_ref,0 + T_range (Z)_T <= hi

so J = U' H U + 2 g' U + const with H = Gamma' Qbar Gamma + Rbar, g = Gamma' Qbar (Phi z_0 + Lam c - d).
H depends only on the design model: it is built (and the Clarabel solver set up) once per model,
and each step only updates the vectors g and the constraint bounds. The unconstrained optimum
U* = -H^{-1} g is one matrix-vector product; when it satisfies every constraint it *is* the QP's
solution (the problem is convex), and without preview its first move is the LQR's -K z_0,
because P is the Riccati solution of the same (A, B, Q, R).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2r_toolkit.controllers.lqr import DesignModel


@dataclass(frozen=True)
class KnownSchedule:
    """The reference of a whole episode as the line knows it in advance (a recipe), SI units.

    Attributes
    ----------
    T_ref, v_ref, u_ff : (K, N)
        Tension references [N], their equilibrium velocities [m/s] and feed-forward torques [N m]
        in force during each step.
    v0 : (K,)
        Inlet speed [m/s].
    """

    T_ref: np.ndarray
    v_ref: np.ndarray
    u_ff: np.ndarray
    v0: np.ndarray


def preview_offsets(model: DesignModel, schedule: KnownSchedule, k: int, horizon: int, T_range: float,
                    v_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets c (H, nz) and targets d (H, nz) of the reference schedule seen from step ``k``.

    The design coordinates are deviations from the equilibrium of the reference in force at
    step k; a later reference shifts the target equilibrium by d_j (scaled like the state) and
    the env's feed-forward torque and inlet speed by known amounts, which enter the Euler model as
    c_j = B_torque du_ff(k + j) + E_inlet dv0(k + j). Steps past the episode repeat its last row.
    """
    K, n = schedule.T_ref.shape
    nz = model.A.shape[0]
    idx = np.minimum(np.arange(k, k + horizon + 1), K - 1)
    dT = schedule.T_ref[idx] - schedule.T_ref[idx[0]]
    dv = schedule.v_ref[idx] - schedule.v_ref[idx[0]]
    du = schedule.u_ff[idx[:-1]] - schedule.u_ff[idx[0]]
    dv0 = schedule.v0[idx[:-1]] - schedule.v0[idx[0]]
    c = np.zeros((horizon, nz))
    c[:, :2 * n] = du @ model.B_torque.T + dv0[:, None] * model.E_inlet[None, :]
    d = np.zeros((horizon, nz))
    d[:, :n], d[:, n:2 * n] = dT[1:] / T_range, dv[1:] / v_range
    return c, d


#: Clarabel tolerances of both MPC implementations: tighter than its defaults (1e-8), which leave
#: actions 1e-4 apart between two formulations of the same QP with this problem's weights.
CLARABEL_TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8,
                       "max_iter": 500}


class CondensedQP:
    """The condensed MPC QP of one design model (see the module docstring).

    Parameters
    ----------
    model : DesignModel
    horizon : int
    T_range : float
        Tension scaling of the design state [N].
    tension_bounds : (float, float) or None
        Bounds on the predicted tensions [N] (steps 1..H).
    """

    def __init__(self, model: DesignModel, horizon: int, T_range: float,
                 tension_bounds: tuple[float, float] | None) -> None:
        A, B, n, H = model.A, model.B, model.n, int(horizon)
        nz = A.shape[0]
        self.n, self.H, self.nz = n, H, nz
        powers = [np.eye(nz)]
        for _ in range(H):
            powers.append(A @ powers[-1])
        self.Phi = np.vstack(powers[1:])                       # (H nz, nz)
        self.Gamma = np.zeros((H * nz, H * n))
        self.Lam = np.zeros((H * nz, H * nz))
        for i in range(H):                                     # z_{i+1} = sum_j A^{i-j} (B a_j + c_j)
            for j in range(i + 1):
                self.Gamma[i * nz:(i + 1) * nz, j * n:(j + 1) * n] = powers[i - j] @ B
                self.Lam[i * nz:(i + 1) * nz, j * nz:(j + 1) * nz] = powers[i - j]
        Qbar = np.kron(np.eye(H), model.Q)
        Qbar[-nz:, -nz:] = model.P
        self.GQ = self.Gamma.T @ Qbar                           # g = GQ (Phi z0 + Lam c - d)
        Hm = self.Gamma.T @ Qbar @ self.Gamma + np.kron(np.eye(H), model.R)
        self.H_matrix = 0.5 * (Hm + Hm.T)
        self.gain = np.linalg.solve(self.H_matrix, self.GQ)     # U* = -gain (free - d)
        self.T_range = float(T_range)
        self.bounds = tension_bounds
        rows = [np.eye(H * n), -np.eye(H * n)]
        if tension_bounds is not None:
            sel = np.zeros((H * n, H * nz))                    # the tension block of every z_j
            for j in range(H):
                sel[j * n:(j + 1) * n, j * nz:j * nz + n] = np.eye(n)
            self.sel = sel
            self.tension_gain = self.T_range * sel @ self.Gamma
            rows += [self.tension_gain, -self.tension_gain]
        self.G_ineq = np.vstack(rows)
        self._solver = None
        self._active: np.ndarray | None = None
        self.warm_hits = 0   # constrained steps solved on the previous active set
        self.unpolished = 0  # constrained steps left at Clarabel's answer (the KKT check failed)

    def free_response(self, z0: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Phi z0 + Lam c: the predicted states with U = 0 (H nz)."""
        free = self.Phi @ z0
        return free if c is None else free + self.Lam @ c.reshape(-1)

    def unconstrained(self, free: np.ndarray, d: np.ndarray | None = None) -> np.ndarray:
        """U* = -H^{-1} g, the optimum without constraints (H N)."""
        return -self.gain @ (free if d is None else free - d.reshape(-1))

    def rhs(self, free: np.ndarray, T_ref0: np.ndarray) -> np.ndarray:
        """Right-hand side h of G_ineq U <= h."""
        ones = np.ones(2 * self.H * self.n)
        if self.bounds is None:
            return ones
        lo, hi = self.bounds
        T_free = np.tile(T_ref0, self.H) + self.T_range * (self.sel @ free)
        return np.r_[ones, hi - T_free, T_free - lo]

    def feasible(self, U: np.ndarray, free: np.ndarray, T_ref0: np.ndarray) -> bool:
        """Whether U satisfies every constraint (exactly, no tolerance)."""
        if np.max(np.abs(U)) > 1.0:
            return False
        if self.bounds is None:
            return True
        lo, hi = self.bounds
        T = np.tile(T_ref0, self.H) + self.T_range * (self.sel @ free) + self.tension_gain @ U
        return bool(T.min() >= lo and T.max() <= hi)

    def solve(self, free: np.ndarray, d: np.ndarray | None, T_ref0: np.ndarray) -> np.ndarray | None:
        """The constrained optimum; None if it cannot be found.

        First the active set of the previous constrained step (it changes slowly along a
        trajectory): the KKT system on it, accepted only if it is feasible with non-negative
        multipliers, which makes it the exact optimum. Otherwise Clarabel (only the vectors change
        between calls) and the same KKT system on the active set of its answer (``polish``).
        """
        g = self.GQ @ (free if d is None else free - d.reshape(-1))
        h = self.rhs(free, T_ref0)
        if self._active is not None:
            x = self._from_active_set(self._active, g, h)
            if x is not None:
                self.warm_hits += 1
                return x
        import clarabel

        if self._solver is None:
            from scipy import sparse

            settings = clarabel.DefaultSettings()
            settings.verbose = False
            for key, val in CLARABEL_TOLERANCES.items():
                setattr(settings, key, val)
            P = sparse.csc_matrix(np.triu(self.H_matrix))
            self._solver = clarabel.DefaultSolver(P, g, sparse.csc_matrix(self.G_ineq), h,
                                                  [clarabel.NonnegativeConeT(h.size)], settings)
        else:
            self._solver.update(q=g, b=h)
        sol = self._solver.solve()
        if sol.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
            self._active = None
            return None
        x = np.asarray(sol.x)
        active = np.flatnonzero(np.asarray(sol.z) > h - self.G_ineq @ x)  # complementarity picks them
        polished = self._kkt(active, g, h)
        self._active = active if polished is not None else None
        if polished is None:
            self.unpolished += 1
            return x
        return polished

    def _from_active_set(self, active: np.ndarray, g: np.ndarray, h: np.ndarray,
                         max_changes: int = 8) -> np.ndarray | None:
        """Start from the active set ``active`` and repair it one constraint at a time.

        Each round solves the KKT system; a negative multiplier drops that constraint, else the
        most violated one joins. Whatever it returns passed :meth:`_kkt`'s optimality check
        (kept as the next step's guess); None after ``max_changes`` rounds.
        """
        work = list(active)
        nx = self.H_matrix.shape[0]
        for _ in range(max_changes + 1):
            sol = self._kkt_solve(np.asarray(work, dtype=np.int64), g, h)
            if sol is None:
                return None
            x, lam = sol[:nx], sol[nx:]
            viol = self.G_ineq @ x - h
            if lam.size and lam.min() < -1e-9:
                work.pop(int(np.argmin(lam)))
            elif viol.max() > 1e-9 * (1.0 + np.abs(h[int(np.argmax(viol))])):
                work.append(int(np.argmax(viol)))
            else:
                self._active = np.asarray(work, dtype=np.int64)
                return x
        return None

    def _kkt_solve(self, active: np.ndarray, g: np.ndarray, h: np.ndarray) -> np.ndarray | None:
        """[x; multipliers] of the KKT system with ``active`` as equalities (None if singular)."""
        nx, na = self.H_matrix.shape[0], active.size
        Ga = self.G_ineq[active]
        kkt = np.zeros((nx + na, nx + na))
        kkt[:nx, :nx], kkt[:nx, nx:], kkt[nx:, :nx] = self.H_matrix, Ga.T, Ga
        try:
            return np.linalg.solve(kkt, np.r_[-g, h[active]])
        except np.linalg.LinAlgError:
            return None

    def _kkt(self, active: np.ndarray, g: np.ndarray, h: np.ndarray) -> np.ndarray | None:
        """The optimum with the constraints ``active`` as equalities, if it is the QP's optimum.

        Returns None unless it is primal feasible and its multipliers are non-negative. (The
        interior-point answer alone can sit 1e-4 from it in action: the cost is flat along some
        directions of U.)
        """
        sol = self._kkt_solve(active, g, h)
        if sol is None:
            return None
        nx = self.H_matrix.shape[0]
        xp, lam = sol[:nx], sol[nx:]
        if np.any(lam < -1e-9) or np.any(self.G_ineq @ xp > h + 1e-9 * (1.0 + np.abs(h))):
            return None
        return xp
