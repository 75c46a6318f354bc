"""A finite-horizon affine model with the EMA action filter, as sparse LP/QP constraints.

The decision vector z stacks, for k = 0..H-1,

    x_{k+1} (nx),  a~_k (nu, the EMA-filtered action),  a_k (nu, the normalised action)

and the model is

    x_{k+1} = A_k x_k + u_scale B_k a~_k + c_k,     a~_k = beta a_k + (1 - beta) a~_{k-1},
    |a_k| <= 1 where ``free[k]``, a_k = 0 otherwise,

with x_0 and a~_{-1} given. ``c_k`` carries the feed-forward torque and the offset of a
linearisation about a trajectory (see :mod:`r2r_toolkit.bounds.trajectory`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class AffineHorizon:
    """Time-varying affine dynamics over H control steps.

    Attributes
    ----------
    A : array (H, nx, nx)
        State transition of each step.
    B : array (H, nx, nu)
        Input matrix of each step, per unit torque [state unit / (N m)].
    c : array (H, nx)
        Affine term of each step (state units).
    x0 : array (nx,)
        State before step 0.
    a_filt0 : array (nu,)
        EMA state a~_{-1} before step 0.
    beta : float
        EMA coefficient in (0, 1].
    u_scale : float
        Torque per unit of filtered action [N m].
    free : array (H,) of bool
        Steps whose action is a decision variable; the others are held at a = 0.
    """

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    x0: np.ndarray
    a_filt0: np.ndarray
    beta: float
    u_scale: float
    free: np.ndarray

    @property
    def H(self) -> int:
        return self.A.shape[0]

    @property
    def nx(self) -> int:
        return self.A.shape[1]

    @property
    def nu(self) -> int:
        return self.B.shape[2]

    @property
    def block(self) -> int:
        return self.nx + 2 * self.nu

    @property
    def size(self) -> int:
        return self.H * self.block

    # ------------------------------------------------------------------ index maps
    def x_index(self, k: int, i: int) -> int:
        """Index in z of state component ``i`` of x_{k+1} (the state after step k)."""
        return k * self.block + i

    def af_index(self, k: int, j: int) -> int:
        return k * self.block + self.nx + j

    def a_index(self, k: int, j: int) -> int:
        return k * self.block + self.nx + self.nu + j

    def state_selector(self, i: int, steps: np.ndarray | None = None) -> sp.csr_matrix:
        """Sparse rows picking state ``i`` after each step in ``steps`` (all when ``None``)."""
        steps = np.arange(self.H) if steps is None else np.asarray(steps, dtype=int)
        cols = steps * self.block + i
        return sp.csr_matrix((np.ones(len(steps)), (np.arange(len(steps)), cols)), shape=(len(steps), self.size))

    def action_slices(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (H, nx), a~ (H, nu), a (H, nu))`` from a solution vector."""
        Z = np.asarray(z).reshape(self.H, self.block)
        return Z[:, : self.nx], Z[:, self.nx: self.nx + self.nu], Z[:, self.nx + self.nu:]

    # ------------------------------------------------------------------ constraints
    def equality(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """``(Aeq, beq)`` with ``Aeq z = beq`` the dynamics and the EMA filter."""
        H, nx, nu, b = self.H, self.nx, self.nu, self.block
        rows, cols, vals = [], [], []
        beq = np.zeros(H * (nx + nu))

        def put(r, c, v):
            rows.append(r)
            cols.append(c)
            vals.append(v)

        for k in range(H):
            r0 = k * (nx + nu)
            # x_{k+1} - A_k x_k - u_scale B_k a~_k = c_k
            for i in range(nx):
                put(r0 + i, k * b + i, 1.0)
                for j in range(nu):
                    if self.B[k, i, j] != 0.0:
                        put(r0 + i, k * b + nx + j, -self.u_scale * self.B[k, i, j])
                if k > 0:
                    for m in range(nx):
                        if self.A[k, i, m] != 0.0:
                            put(r0 + i, (k - 1) * b + m, -self.A[k, i, m])
            beq[r0: r0 + nx] = self.c[k] + (self.A[0] @ self.x0 if k == 0 else 0.0)
            # a~_k - beta a_k - (1 - beta) a~_{k-1} = 0
            for j in range(nu):
                put(r0 + nx + j, k * b + nx + j, 1.0)
                put(r0 + nx + j, k * b + nx + nu + j, -self.beta)
                if k > 0:
                    put(r0 + nx + j, (k - 1) * b + nx + j, -(1.0 - self.beta))
            beq[r0 + nx: r0 + nx + nu] = (1.0 - self.beta) * self.a_filt0 if k == 0 else 0.0
        Aeq = sp.csr_matrix((vals, (rows, cols)), shape=(H * (nx + nu), self.size))
        return Aeq, beq

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds on z: |a_k| <= 1 on free steps, a_k = 0 elsewhere."""
        lo = np.full(self.size, -np.inf)
        hi = np.full(self.size, np.inf)
        for k in range(self.H):
            idx = [self.a_index(k, j) for j in range(self.nu)]
            lim = 1.0 if self.free[k] else 0.0
            lo[idx], hi[idx] = -lim, lim
        return lo, hi

    def base_constraints(self, z) -> list:
        """cvxpy constraints of the dynamics, the filter and the action limits on variable ``z``."""
        Aeq, beq = self.equality()
        lo, hi = self.action_bounds()
        a_idx = np.flatnonzero(np.isfinite(lo))
        return [Aeq @ z == beq, z[a_idx] >= lo[a_idx], z[a_idx] <= hi[a_idx]]
