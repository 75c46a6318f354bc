"""Least rise time under the actuator limits: a sequence of feasibility LPs.

Definition (the one :mod:`r2r_toolkit.evaluation` measures): for a step of output y from
y_from to y_to at the step instant t_s, with samples y_j after each control step j >= 0 of the
horizon (time t_s + (j + 1) dt),

* j10 = the first j with y_j reached 10 % of the step (y_j >= y_from + 0.1 (y_to - y_from) for
  an upward step), j90 likewise for 90 %;
* the 10-90 % rise time is (j90 - j10) dt; the time to 90 % is (j90 + 1) dt from t_s.

For a candidate pair (j10, D) the LP asks for actions in the limits with

    y_i <= y10 for i < j10,   y_{j10} >= y10,   y_i >= y90 for every i >= j10 + D (to the end),

plus any extra state bounds (e.g. adjacent tensions). Feasibility is monotone in D for fixed
j10 (the output must reach 90 % and stay), so D is bisected, and j10 is scanned over the
run-up allowed. ``y_i <= y10`` relaxes the metric's strict ``y_i < y10``, and "stay" is only
asked of the least D, so the least feasible D is a lower bound on the rise time of any input
sequence whose output stays above 90 % once there (every settling controller), on the model
the LP is built on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from r2r_toolkit.bounds.horizon import AffineHorizon

BIG = 1e6


@dataclass(frozen=True)
class StateBound:
    """Bounds lo <= x_i <= hi on state component ``i`` after every step of the horizon."""

    index: int
    lo: float
    hi: float


@dataclass
class RiseSolution:
    """Result of :func:`min_rise_time`.

    Attributes
    ----------
    steps : int or None
        Least D = j90 - j10 in control steps (None: the output cannot reach 90 % and stay).
    j10 : int or None
        Sample index of the 10 % crossing of the optimum.
    actions : array (H, nu) or None
        Optimal normalised actions.
    n_lp : int
        LPs solved.
    """

    steps: int | None
    j10: int | None
    actions: np.ndarray | None
    n_lp: int


class _Feasibility:
    """One compiled parametric LP: lb <= s * y <= ub plus fixed state bounds."""

    def __init__(self, hz: AffineHorizon, out: int, sign: float, bounds: Sequence[StateBound]):
        import cvxpy as cp

        self.hz = hz
        z = cp.Variable(hz.size)
        Y = hz.state_selector(out)
        self.lb = cp.Parameter(hz.H)
        self.ub = cp.Parameter(hz.H)
        cons = hz.base_constraints(z) + [self.lb <= sign * (Y @ z), sign * (Y @ z) <= self.ub]
        for b in bounds:
            S = hz.state_selector(b.index)
            cons += [S @ z >= b.lo, S @ z <= b.hi]
        self.z = z
        self.problem = cp.Problem(cp.Minimize(0), cons)
        self.n = 0

    def __call__(self, lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        import cvxpy as cp

        self.lb.value, self.ub.value = lb, ub
        self.n += 1
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if self.problem.status not in ("optimal", "optimal_inaccurate"):
            return None
        return np.asarray(self.z.value)


def min_rise_time(hz: AffineHorizon, out: int, y_from: float, y_to: float,
                  bounds: Sequence[StateBound] = (), low: float = 0.1, high: float = 0.9,
                  max_run_up: int | None = None) -> RiseSolution:
    """Least 10-90 % rise time (in steps) of state ``out`` over horizon ``hz``.

    Parameters
    ----------
    hz : AffineHorizon
        Starts at the step instant.
    out : int
        State index of the stepped output.
    y_from, y_to : float
        Step start and end values (output units).
    bounds : sequence of StateBound
        Extra state bounds over the whole horizon.
    low, high : float
        Fractions of the step defining the rise (0.1, 0.9).
    max_run_up : int, optional
        Largest j10 scanned (default: H // 2).
    """
    s = 1.0 if y_to >= y_from else -1.0
    y10 = s * (y_from + low * (y_to - y_from))
    y90 = s * (y_from + high * (y_to - y_from))
    H = hz.H
    lp = _Feasibility(hz, out, s, bounds)
    J = H // 2 if max_run_up is None else min(max_run_up, H - 2)
    best, best_j, best_z = None, None, None

    def feasible(j10: int, D: int):
        lb = np.full(H, -BIG)
        ub = np.full(H, BIG)
        ub[:j10] = y10
        lb[j10] = y10
        lb[j10 + D:] = np.maximum(lb[j10 + D:], y90)
        return lp(lb, ub)

    for j10 in range(J + 1):
        hi = (H - 1 - j10) if best is None else best - 1
        if hi < 1:
            continue
        z_hi = feasible(j10, hi)
        if z_hi is None:
            continue
        lo_d, zbest = 0, z_hi  # invariant: lo_d infeasible (D = 0 asks y10 >= y90), hi feasible
        while hi - lo_d > 1:
            mid = (lo_d + hi) // 2
            zm = feasible(j10, mid)
            if zm is None:
                lo_d = mid
            else:
                hi, zbest = mid, zm
        best, best_j, best_z = hi, j10, zbest
    actions = hz.action_slices(best_z)[2] if best_z is not None else None
    return RiseSolution(best, best_j, actions, lp.n)


def min_time_to(hz: AffineHorizon, out: int, y_from: float, y_to: float,
                bounds: Sequence[StateBound] = (), high: float = 0.9) -> RiseSolution:
    """Least j90 (steps after the step instant) with the output at ``high`` of the step and staying.

    The time from the step instant is ``(j90 + 1) dt``; ``j10`` of the result is None.
    """
    s = 1.0 if y_to >= y_from else -1.0
    y90 = s * (y_from + high * (y_to - y_from))
    H = hz.H
    lp = _Feasibility(hz, out, s, bounds)

    def feasible(j: int):
        lb = np.full(H, -BIG)
        lb[j:] = y90
        return lp(lb, np.full(H, BIG))

    hi, z_hi = H - 1, feasible(H - 1)
    if z_hi is None:
        return RiseSolution(None, None, None, lp.n)
    lo = -1  # invariant: lo infeasible, hi feasible
    while hi - lo > 1:
        mid = (lo + hi) // 2
        zm = feasible(mid)
        if zm is None:
            lo = mid
        else:
            hi, z_hi = mid, zm
    return RiseSolution(hi, None, hz.action_slices(z_hi)[2], lp.n)
