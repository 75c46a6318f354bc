"""Least tracking error (MAE: an LP, RMSE: a QP) of outputs over a horizon."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from r2r_toolkit.bounds.horizon import AffineHorizon
from r2r_toolkit.bounds.rise import StateBound


def min_tracking_error(hz: AffineHorizon, outputs: Sequence[int], ref: np.ndarray, norm: str,
                       bounds: Sequence[StateBound] = (), caps: Sequence[tuple[int, float]] = ()
                       ) -> tuple[float, np.ndarray]:
    """Minimise the summed absolute (``norm="l1"``) or squared (``"l2"``) error of ``outputs``.

    Parameters
    ----------
    outputs : sequence of int
        State indices whose error counts.
    ref : array (H, len(outputs))
        References of the outputs after each step.
    bounds : sequence of StateBound
        Extra state bounds.
    caps : sequence of (int, float)
        ``(k, c)``: output ``outputs[k]``'s summed |e| over the horizon is at most ``c`` [N steps].
        With them the problem is a point of the front between the outputs (e.g. the least line
        error at a given error of the stepped section).

    Returns
    -------
    total, actions
        The least sum over every step and output of |e| [N] or e^2 [N^2], and the optimal
        normalised actions (H, nu).
    """
    import cvxpy as cp

    if norm not in ("l1", "l2"):
        raise ValueError(f"norm={norm!r}: must be 'l1' or 'l2'")
    z = cp.Variable(hz.size)
    cons = hz.base_constraints(z)
    for b in bounds:
        S = hz.state_selector(b.index)
        cons += [S @ z >= b.lo, S @ z <= b.hi]
    errs = [hz.state_selector(i) @ z - ref[:, j] for j, i in enumerate(outputs)]
    for k, c in caps:
        cons.append(cp.sum(cp.abs(errs[k])) <= c)
    e = cp.hstack(errs)
    obj = cp.sum(cp.abs(e)) if norm == "l1" else cp.sum_squares(e)
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"tracking {norm} problem: solver status {prob.status}")
    return float(prob.value), hz.action_slices(z.value)[2]
