"""Least rise time under the actuator limits: a sequence of feasibility LPs.

Definition (the one :mod:`r2r_toolkit.evaluation` measures): for a step of output y from
y_from to y_to at the step instant t_s, with samples y_j after each control step j >= 0 of the
horizon (time t_s + (j + 1) dt),

* j10 = the first j with y_j reached 10 % of the step (y_j >= y_from + 0.1 (y_to - y_from) for
  an upward step), j90 likewise for 90 %;
* the 10-90 % rise time is (j90 - j10) dt; the time to 90 % is (j90 + 1) dt from t_s.

For a run-up j (samples kept at or below 10 %) and a length D the LP F(j, D) asks for actions
in the limits with

    y_i <= y10 for i < j,   y_i >= y90 for every i >= j + D (to the end),

plus any extra state bounds (e.g. adjacent tensions). Feasibility is monotone in D, which is
bisected; every run-up the horizon allows is covered (see :func:`min_rise_time` for the two
facts that avoid an LP per (j, D)). ``y_i <= y10`` relaxes the metric's strict ``y_i < y10``,
and "stay" is only asked of the least D, so the least feasible D is a lower bound on the rise
time of any input sequence whose output stays above 90 % once there (every settling
controller), on the model the LP is built on, when the horizon runs to the episode's end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from r2r_toolkit.bounds.horizon import AffineHorizon

BIG = 1e6
UNSETTLED = object()  # an LP the solver could neither solve nor prove infeasible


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
    unsettled : int
        LPs the solver could neither solve nor prove infeasible, counted as feasible (so the
        bound can only be lower than the exact one); ``actions`` then come from the least D
        with a solved LP.
    """

    steps: int | None
    j10: int | None
    actions: np.ndarray | None
    n_lp: int
    unsettled: int = 0


class _Feasibility:
    """One compiled parametric LP: lb <= s * y <= ub plus fixed state bounds (cvxpy + Clarabel)."""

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
        self.unsettled = 0

    def __call__(self, lb: np.ndarray, ub: np.ndarray):
        """A feasible z; None when the solver proves the LP infeasible; :data:`UNSETTLED` else.

        A failed or unfinished solve is never read as infeasible (that could rule out a run-up
        wrongly and raise the bound); the searches below count it as feasible, which can only
        lower the bound.
        """
        import cvxpy as cp

        self.lb.value, self.ub.value = lb, ub
        self.n += 1
        for kw in ({}, {"max_iter": 400, "static_regularization_constant": 1e-7}):
            try:
                self.problem.solve(solver=cp.CLARABEL, **kw)
            except cp.error.SolverError:
                continue
            if self.problem.status in ("infeasible", "infeasible_inaccurate"):
                return None
            if self.problem.status in ("optimal", "optimal_inaccurate"):
                return np.asarray(self.z.value)
        self.unsettled += 1
        return UNSETTLED


def min_rise_time(hz: AffineHorizon, out: int, y_from: float, y_to: float,
                  bounds: Sequence[StateBound] = (), low: float = 0.1, high: float = 0.9,
                  max_run_up: int | None = None, scan: bool = True) -> RiseSolution:
    """Least 10-90 % rise time (in steps) of state ``out`` over horizon ``hz``.

    Parameters
    ----------
    hz : AffineHorizon
        Starts at the step instant. For a bound on the episode, it runs to the episode's end:
        a rise that ends after the horizon is not covered.
    out : int
        State index of the stepped output.
    y_from, y_to : float
        Step start and end values (output units).
    bounds : sequence of StateBound
        Extra state bounds over the whole horizon.
    low, high : float
        Fractions of the step defining the rise (0.1, 0.9).
    max_run_up : int, optional
        Largest j10 searched; default None: every j10 the horizon allows (the bound). A limit
        gives the least rise among those run-ups only, not a bound.
    scan : bool
        Rule out or improve every shorter run-up (default). False: only the longest run-up
        is bisected, a quick search for a trajectory to linearise about, not a bound.

    Notes
    -----
    Write F(j, D) for "y_i <= y10 for i < j and y_i >= y90 for i >= j + D" (the LP of the
    module docstring without y_j >= y10: a trajectory feasible for (j, D) has its first 10 %
    sample at some j' >= j and its 90 % sample by j + D, so it rises in D' <= D and is feasible
    for (j', D') with y_j' >= y10; the least D is the same). Two facts make the search exact
    without an LP per (j, D):

    * F(j, D) implies F(a, D + j - a) for every a <= j (its constraints are a subset), so one
      infeasible F(a, D + w) rules out F(j, D) for every j in [a, a + w];
    * F(j + 1, H - 2 - j) implies F(j, H - 1 - j) ("below 10 % for j + 1 samples, at 90 % at
      the end" is harder than for j): the longest possible run-up is bisected, and no j10
      beyond it is feasible.

    The scan visits j10 upward with a width w that doubles while F(a, best - 1 + w) is
    infeasible and halves when it is feasible, so every j10 up to the longest run-up is
    either ruled out by an infeasible LP or bisected.
    """
    s = 1.0 if y_to >= y_from else -1.0
    y10 = s * (y_from + low * (y_to - y_from))
    y90 = s * (y_from + high * (y_to - y_from))
    H = hz.H
    lp = _Feasibility(hz, out, s, bounds)

    def feasible(j10: int, D: int):
        lb = np.full(H, -BIG)
        ub = np.full(H, BIG)
        ub[:j10] = y10
        lb[j10 + D:] = y90
        return lp(lb, ub)

    def holds(r) -> bool:  # feasible, or unsettled (counted feasible: only ever lowers the bound)
        return r is not None

    # longest run-up: the largest j with F(j, H - 1 - j) (monotone in j)
    J = H - 2 if max_run_up is None else min(int(max_run_up), H - 2)
    z0 = feasible(0, H - 1) if J >= 0 else None
    if not holds(z0):
        return RiseSolution(None, None, None, lp.n, lp.unsettled)
    zJ = feasible(J, H - 1 - J)
    if not holds(zJ):
        lo_j, hi_j, zJ = 0, J, z0  # lo_j holds, hi_j does not
        while hi_j - lo_j > 1:
            mid = (lo_j + hi_j) // 2
            zm = feasible(mid, H - 1 - mid)
            if holds(zm):
                lo_j, zJ = mid, zm
            else:
                hi_j = mid
        J = lo_j
    solved = {"z": None}

    def keep(z):
        if z is not None and z is not UNSETTLED:
            solved["z"] = z

    def least_d(j10: int, hi: int, z_hi):
        keep(z_hi)
        lo_d = 0  # invariant: lo_d infeasible (D = 0 asks y <= y10 and >= y90 at j10), hi holds
        while hi - lo_d > 1:
            mid = (lo_d + hi) // 2
            zm = feasible(j10, mid)
            if holds(zm):
                hi = mid
                keep(zm)
            else:
                lo_d = mid
        return hi

    # start from the longest run-up (usually the best), then rule out or improve every other j10
    best = least_d(J, H - 1 - J, zJ)
    best_j = J
    a, w = 0, 0
    while scan and a < J and best > 1:
        D = best - 1
        w = min(w, H - 1 - D - a, J - 1 - a)
        if w < 0:
            break
        z = feasible(a, D + w)
        if not holds(z):  # rules out a .. a + w
            a += w + 1
            w = 2 * w + 1
        elif w > 0:
            w //= 2
        else:  # F(a, best - 1) holds: bisect below it
            best, best_j = least_d(a, D, z), a
            a += 1
    z = solved["z"]
    actions = hz.action_slices(z)[2] if z is not None else None
    return RiseSolution(best, best_j, actions, lp.n, lp.unsettled)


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
        return RiseSolution(None, None, None, lp.n, lp.unsettled)
    z_ok = None if z_hi is UNSETTLED else z_hi
    lo = -1  # invariant: lo infeasible, hi feasible (or unsettled: counted feasible, only lowers it)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        zm = feasible(mid)
        if zm is None:
            lo = mid
        else:
            hi = mid
            z_ok = z_ok if zm is UNSETTLED else zm
    return RiseSolution(hi, None, None if z_ok is None else hz.action_slices(z_ok)[2], lp.n, lp.unsettled)
