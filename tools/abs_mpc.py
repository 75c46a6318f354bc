"""An MPC whose stage cost is the line MAE's own (absolute tension errors), scored beside the tuned LQR.

    python tools/abs_mpc.py [--horizon 50] [--weight 10] [--step-weight 1.05] [--quadratic 0] [--deadband 0] [--band 0]
                           [--window 0]
                           [--cases step,mismatch_ea_high,...] [eval overrides ...]

Every step it solves, on the linearisation at the reference in force (the tuned LQR's model, EMA
filter included), the linear program-like problem

    min  w sum_k sum_i s_i max(|T_i,k - T_ref,i| - d, 0) + q |Q_T^1/2 z_T,k|^2 + |Q_v^1/2 z_v,k|^2 + |R^1/2 a_k|^2
         + |P^1/2 z_H|^2,    |a_k| <= 1,

over ``--horizon`` steps, and applies the first action. s_i is ``--step-weight`` for the sections
whose tension reference has changed since the episode began and 1 for the others; ``--quadratic``
is q, the share of the tuned LQR's quadratic tension cost that stays in the stage cost (0: none);
``--deadband`` is d [N] (0: the plain absolute error). With q = 1, d = 0.1 and w = 6.25 k it is the
APG learner's training objective with ``algo.tension_abs_weight=k`` in the LQR's weights (the
reward's squared tension term is the LQR's 6.25 per N^2 there): the reward's own regulation
inside the deadband, the absolute error outside it.
The velocity, action and terminal terms are the tuned LQR's (conf/controller/lqr.yaml). The tool
prints, per case, every section's MAE, the line MAE and the mean episode reward of both
controllers on the case's own episodes, and the MPC's median solve time. It is a probe of what a causal controller with the
metric's own cost reaches (docs/apg.md, "The line MAE on the step cases"), not a controller of
``conf/controller``: it solves with cvxpy and Clarabel, a few ms a step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from r2r_toolkit.controllers.mpc_cvxpy import CvxpyMPCController, _sqrt_psd


class _AbsProblem:
    """The MPC problem of one design model, DPP in z0 and the section weights."""

    def __init__(self, m, H: int, n: int, T_range: float, weight: float, quadratic: float,
                 deadband: float = 0.0, band: float = 0.0) -> None:  # quadratic: the default of quad_w
        import cvxpy as cp

        nz = m.A.shape[0]
        self.z0 = cp.Parameter(nz, name="z0")
        self.section_w = cp.Parameter(n, nonneg=True, name="section_w")
        self.quad_w = cp.Parameter(nonneg=True, name="quad_w", value=float(quadratic))
        self.Z, self.U = cp.Variable((nz, H + 1)), cp.Variable((n, H))
        Z, U = self.Z, self.U
        cons = []
        if band > 0:  # e = s + r, |s| <= band: q |s|^2 + w |r|, the quadratic within the band alone
            S = cp.Variable((n, H))
            cons.append(cp.abs(T_range * S) <= band)
            err = cp.abs(T_range * (Z[:n, 1:] - S))
            quad_z = S[:, :H - 1]
        else:
            err = cp.abs(T_range * Z[:n, 1:])  # (n, H) [N]
            quad_z = Z[:n, 1:H]
        if deadband > 0:
            err = cp.pos(err - deadband)
        cost = weight * cp.sum(self.section_w @ err)
        cost += self.quad_w * cp.sum_squares(_sqrt_psd(m.Q[:n, :n]) @ quad_z)
        cost += cp.sum_squares(_sqrt_psd(m.Q[n:2 * n, n:2 * n]) @ Z[n:2 * n, 1:H])
        cost += cp.sum_squares(_sqrt_psd(m.R) @ U) + cp.sum_squares(_sqrt_psd(m.P) @ Z[:, H])
        cons += [Z[:, 0] == self.z0, Z[:, 1:] == m.A @ Z[:, :H] + m.B @ U, U <= 1.0, U >= -1.0]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("the absolute-error MPC problem is not DPP")


class AbsErrorMPC(CvxpyMPCController):
    """Receding-horizon control on the absolute tension errors (module docstring).

    Parameters
    ----------
    plant, spec
        The design line and the task.
    weight : float
        w: the cost of 1 N of tension error for one step [1/N].
    step_weight : float
        s_i of a section whose reference has changed since the episode began.
    quadratic : float
        q: the share of the design model's quadratic tension cost kept.
    deadband : float
        d [N]: tension errors below it cost nothing in the absolute term.
    window : int
        W [steps] (0: off): the cost above holds for W steps after each change of the tension
        reference; at every other step the MPC is the quadratic one (the design model's Q, q = 1,
        no absolute term), so only a reference change's transient is priced in absolute error.
    band : float
        b [N] (0: off): the quadratic term prices only the part of an error within +-b and the
        absolute term the rest, ``q e^2`` for ``|e| <= b`` and ``q b^2 + w (|e| - b)`` beyond (the
        equivalent split when ``w > 2 q b``; convex), so the regulation of small errors is the
        quadratic's and a transient's is the absolute error's.
    **kwargs
        As :class:`~r2r_toolkit.controllers.mpc.MPCBase` (``horizon``, the LQR weights).
    """

    name = "mpc_abs"

    def __init__(self, plant, spec, weight: float = 10.0, step_weight: float = 1.0, quadratic: float = 0.0,
                 deadband: float = 0.0, band: float = 0.0, window: int = 0, **kwargs) -> None:
        self.weight, self.step_weight, self.quadratic = float(weight), float(step_weight), float(quadratic)
        self.deadband, self.band, self.window = float(deadband), float(band), int(window)
        if self.window > 0 and self.band > 0:  # outside the window the band would leave large errors unpriced
            raise ValueError(f"window={self.window} with band={self.band:g}: use one or the other")
        super().__init__(plant, spec, polish=False, tension_bounds=None, augment_ema=True, **kwargs)

    def build_solver(self, m) -> _AbsProblem:
        return _AbsProblem(m, self.horizon, self.n, self.spec.T_range, self.weight, self.quadratic, self.deadband,
                           self.band)

    def reset(self) -> None:
        super().reset()
        self.first_ref: np.ndarray | None = None
        self.prev_ref: np.ndarray | None = None
        self.since_change = np.inf  # steps since the tension reference last changed

    def act(self, obs: np.ndarray) -> np.ndarray:
        import cvxpy as cp

        d = self.decode(obs)
        if self.first_ref is None:
            self.first_ref = d.T_ref.copy()
        m = self.model_for(d)
        p = self.problem_for(m)
        z = self.state(obs, d)
        p.z0.value = z
        if self.prev_ref is not None and np.any(np.abs(d.T_ref - self.prev_ref) > 1e-9):
            self.since_change = 0
        elif self.prev_ref is not None:
            self.since_change += 1
        self.prev_ref = d.T_ref.copy()
        section_w = np.where(np.abs(d.T_ref - self.first_ref) > 1e-9, self.step_weight, 1.0)
        if self.window > 0 and not self.since_change < self.window:  # outside a transient: the quadratic MPC
            p.section_w.value, p.quad_w.value = np.zeros(self.n), 1.0
        else:
            p.section_w.value, p.quad_w.value = section_w, self.quadratic
        t0 = time.perf_counter()
        try:
            p.problem.solve(solver=cp.CLARABEL, warm_start=True)
            ok = p.problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and p.U.value is not None
        except Exception:  # a solver failure falls back to the LQR, never ends the rollout
            ok = False
        self.solve_times.append(time.perf_counter() - t0)
        if not ok:
            self.fallbacks += 1
            return np.clip(-m.K @ z, -1.0, 1.0)
        return np.clip(np.asarray(p.U.value[:, 0]).reshape(self.n), -1.0, 1.0)


def main(argv: list[str] | None = None) -> None:
    import sys

    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from plan_track import scores, tuned_lqr, tuned_lqr_weights

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--horizon", type=int, default=50, help="prediction horizon [steps] (default 50)")
    p.add_argument("--weight", type=float, default=10.0, help="w, per N of tension error a step (default 10)")
    p.add_argument("--step-weight", type=float, default=1.05, help="s of the stepped sections (default 1.05)")
    p.add_argument("--quadratic", type=float, default=0.0, help="q, share of the quadratic tension cost (default 0)")
    p.add_argument("--deadband", type=float, default=0.0, help="d [N], the absolute term's deadband (default 0)")
    p.add_argument("--band", type=float, default=0.0,
                   help="b [N]: the quadratic prices only errors within +-b, the absolute term the rest (default 0: off)")
    p.add_argument("--window", type=int, default=0,
                   help="W [steps]: the absolute cost only for W steps after a reference change (default 0: always)")
    p.add_argument("--cases", default="step", help="comma-separated conf/case names (default step)")
    p.add_argument("overrides", nargs="*", help="r2r eval overrides applied to every case")
    a = p.parse_args(argv)
    if a.window > 0 and a.band > 0:
        p.error(f"--window {a.window} with --band {a.band:g}: use one or the other")
    print(f"mpc_abs: horizon {a.horizon}, w {a.weight:g}, step weight {a.step_weight:g}, quadratic {a.quadratic:g}, "
          f"deadband {a.deadband:g} N, band {a.band:g} N, window {a.window} steps")
    for i, case in enumerate(a.cases.split(",")):
        cfg = compose("eval", [f"case={case}", *a.overrides])
        plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
        n = plant.n_sections
        if i == 0:
            print("| case | controller | " + " | ".join(f"section {j + 1} MAE (N)" for j in range(n))
                  + " | line MAE (N) | episode reward |")
            print("|---|---|" + "---|" * (n + 2))
        mpc = AbsErrorMPC(plant, task, a.weight, a.step_weight, a.quadratic, a.deadband, a.band, a.window,
                          horizon=a.horizon,
                          **tuned_lqr_weights())
        res = scores(cfg, {"lqr": tuned_lqr(cfg, plant, task), "mpc_abs": mpc})
        for name, (e, reward) in res.items():
            print(f"| {case} | {name} | " + " | ".join(f"{x:.4f}" for x in e) + f" | {e.mean():.5f} | {reward:.5g} |",
                  flush=True)
        st = mpc.stats()
        print(f"(mpc_abs on {case}: median solve {1e3 * st['solve_time_median_s']:.1f} ms, "
              f"{st['fallbacks']} fallbacks to the LQR)", flush=True)


if __name__ == "__main__":
    main()
