"""Bounds for a case on a plant: what the physics allows, keyed like metrics.json."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from r2r_toolkit.bounds.noise import noise_floor
from r2r_toolkit.bounds.reward import reward_bound
from r2r_toolkit.bounds.rise import StateBound, min_rise_time, min_time_to
from r2r_toolkit.bounds.tracking import min_tracking_error
from r2r_toolkit.bounds.trajectory import horizon_about, measured, rollout
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import ReferenceSchedule, TaskSpec


@dataclass(frozen=True)
class BoundOptions:
    """Numerical options of :func:`compute_bounds`.

    Parameters
    ----------
    rise_horizon : int or None
        Steps after the step instant over which the rise LPs run (the output must stay above
        90 % to its end); None (default): to the end of the episode, the only choice that
        covers every rise the metric can measure.
    max_run_up : int or None
        Largest 10 % crossing index searched (a run-up below 10 % is allowed before it); None
        (default): every run-up the horizon allows. With a limit (or a shorter horizon) the
        rise value is the least over those run-ups only, not a bound (``covers_episode``
        false in the details).
    adjacent_limits : tuple of float or None
        Limits [N] on the other sections' deviation from their reference; None = unconstrained.
    iterations : int
        Most successive linearisations.
    torque_margin : float
        Extra variant of the unconstrained rise bound with the residual limit widened by this
        fraction (to cover process noise adding torque); 0 skips it.
    tracking : bool
        Compute the MAE/RMSE bounds of a step case.
    front_step_mae : tuple of float
        Caps [N] on the stepped section's MAE. For each, the least line MAE (every section) of a
        causal controller whose stepped section's MAE stays within the cap: a point of the front
        between the two metrics (``details.tracking_front``). Empty (default): none.
    """

    rise_horizon: int | None = None
    max_run_up: int | None = None
    adjacent_limits: tuple = (None, 0.82)
    iterations: int = 3
    torque_margin: float = 0.2
    tracking: bool = True
    front_step_mae: tuple = ()


def _case_parts(case: Any) -> tuple[str, ReferenceSchedule, int | None, dict, bool]:
    from r2r_toolkit.config import to_plain
    from r2r_toolkit.task import reference_from_dict

    c = dict(to_plain(case))
    ref = c.get("reference", {})
    ref = ref if isinstance(ref, ReferenceSchedule) else reference_from_dict(ref)
    if not isinstance(ref, ReferenceSchedule):
        raise ValueError("case.reference: a bound needs a fixed schedule, not a distribution")
    scale = (c.get("line") or {}).get("scale")
    if scale:  # the bounds simulate the plant they are given, with its own feed-forward
        from r2r_toolkit.errors import ConfigError

        raise ConfigError(f"case.line.scale={scale}: case {c.get('name', 'case')} simulates a line other than the "
                          "design line, and the bounds are computed for matched cases only; for that line's own "
                          "limits give its parameters as the plant (plant.<field>=...) with a case on the design line")
    sec = c.get("stepped_section")
    return str(c.get("name", "case")), ref, (None if sec is None else int(sec)), dict(c.get("metrics") or {}), \
        bool(c.get("noise", True))


def _step_index(T_ref: np.ndarray, j: int) -> int:
    changes = np.flatnonzero(np.abs(np.diff(T_ref[:, j])) > 1e-9)
    if changes.size == 0:
        raise ValueError(f"case.stepped_section={j + 1}: its tension reference never steps")
    return int(changes[0]) + 1


def _adjacent(n: int, j: int, T_ref_after: np.ndarray, limit: float | None) -> list[StateBound]:
    if limit is None:
        return []
    return [StateBound(i, T_ref_after[i] - limit, T_ref_after[i] + limit) for i in range(n) if i != j]


def _successive(plant, task, ref, k0, free_from, H, solve, iterations, final=None):
    """Solve on a linearisation, roll out, re-linearise; return (value, solution, rollout, iters).

    ``final`` (optional): the exact, costlier solve, run once on the last linearisation after
    ``solve`` (a quick search that only has to find a good trajectory to linearise about) has
    converged; its value is the one returned.
    """
    K, N = task.max_steps, plant.n_sections
    ro = rollout(plant, task, ref, np.zeros((K, N)))
    value, sol, it, hz = None, None, 0, None

    def roll(sol):
        acts = np.zeros((K, N))
        acts[k0:k0 + H] = sol
        return rollout(plant, task, ref, acts)

    for _ in range(iterations):
        it += 1
        hz = horizon_about(plant, task, ro, k0, free_from, H)
        new_value, sol = solve(hz)
        if sol is None:
            break
        ro = roll(sol)
        done = value is not None and abs(new_value - value) <= 1e-6 * max(1.0, abs(value))
        value = new_value
        if done:
            break
    if final is not None and hz is not None:
        value, fsol = final(hz)
        if fsol is not None:
            sol, ro = fsol, roll(fsol)
        return value, sol, ro, it
    if sol is None:
        return None, None, ro, it
    return value, sol, ro, it


def _rise_bounds(plant, task, ref, j, k_s, windows, opts) -> dict:
    n, dt, K = plant.n_sections, plant.dt, task.max_steps
    T_sched, _ = ref.build(n, K, dt)
    y0, y1 = float(T_sched[k_s - 1, j]), float(T_sched[k_s, j])
    H = K - k_s if opts.rise_horizon is None else min(opts.rise_horizon, K - k_s)
    lo, hi = windows.get("rise_low_pct", 10.0) / 100, windows.get("rise_high_pct", 90.0) / 100
    variants = [(lim, 1.0) for lim in opts.adjacent_limits]
    if opts.torque_margin > 0:
        variants.append((None, 1.0 + opts.torque_margin))
    out = {}
    for lim, factor in variants:
        t = dataclasses.replace(task, u_scale=task.u_scale * factor)
        bnds = _adjacent(n, j, T_sched[k_s], lim)
        label = "adjacent_free" if lim is None else f"adjacent_{lim:g}N"
        if factor != 1.0:
            label += f"_torque_x{factor:g}"
        stats: dict = {}

        def solve_rise(hz, bnds=bnds, scan=False, stats=stats):
            s = min_rise_time(hz, j, y0, y1, bnds, lo, hi, opts.max_run_up, scan=scan)
            stats.update(lps=stats.get("lps", 0) + s.n_lp, unsettled=stats.get("unsettled", 0) + s.unsettled)
            if scan:
                stats["j10"] = s.j10
            return (s.steps, s.actions) if s.steps is not None else (None, None)

        def solve_t90(hz, bnds=bnds):
            s = min_time_to(hz, j, y0, y1, bnds, hi)
            return (s.steps, s.actions) if s.steps is not None else (None, None)

        D, _, ro, it = _successive(plant, t, ref, k_s, k_s, H, solve_rise, opts.iterations,
                                   final=lambda hz, bnds=bnds, stats=stats: solve_rise(hz, bnds, True, stats))
        J90, _, ro90, _ = _successive(plant, t, ref, k_s, k_s, H, solve_t90, opts.iterations)
        entry = {"adjacent_limit": lim, "u_scale": t.u_scale, "iterations": it, "horizon_steps": H,
                 "max_run_up": opts.max_run_up, "run_up_j10": stats.get("j10"),
                 # a true bound (on the linearisation) only over every run-up and rise the episode allows
                 "covers_episode": H == K - k_s and opts.max_run_up is None,
                 "lps": stats.get("lps", 0), "unsettled_lps": stats.get("unsettled", 0)}
        if D is None:
            entry.update(rise_steps=None, rise_time=None, rise_time_resimulated=None)
        else:
            m = measured(ro, dt, j + 1, windows)
            # the harness interpolates crossings: a sampled rise of D steps is > (D - 1) dt
            entry.update(rise_steps=int(D), rise_time=(D - 1) * dt, rise_time_sampled=D * dt,
                         rise_time_resimulated=m["rise_time"],
                         adjacent_max_deviation_resimulated=m["adjacent_max_deviation"])
        if J90 is None:
            entry.update(time_to_90=None)
        else:
            entry.update(time_to_90=(J90 + 1) * dt,
                         time_to_90_resimulated=_time_to(ro90, j, k_s, H, y0, y1, hi, dt))
        out[label] = entry
    return out


def _time_to(ro, j, k_s, H, y0, y1, hi, dt) -> float | None:
    """Re-simulated first time [s] after the step from which the output stays at ``hi`` (over H steps)."""
    s = 1.0 if y1 >= y0 else -1.0
    y = s * (ro.T[k_s + 1:k_s + 1 + H, j] - y0)
    ok = y >= hi * abs(y1 - y0)
    stay = np.flatnonzero(~ok)
    first = 0 if stay.size == 0 else int(stay[-1]) + 1
    return None if first >= len(y) else (first + 1) * dt


def _tracking_bounds(plant, task, ref, j, k_s, windows, opts) -> dict:
    n, dt, K = plant.n_sections, plant.dt, task.max_steps
    T_sched, _ = ref.build(n, K, dt)
    out = {}
    runs = [("causal", k_s, None), ("clairvoyant", 0, None)]
    runs += [("causal", k_s, lim) for lim in opts.adjacent_limits if lim is not None]
    for who, k0, lim in runs:
        bnds = _adjacent(n, j, T_sched[k_s], lim)
        H = K - k0
        for outputs, key in (([j], "step"), (list(range(n)), "tension")):
            if key == "tension" and lim is not None:
                continue
            for norm in ("l1", "l2"):
                def solve(hz, outputs=outputs, norm=norm, bnds=bnds, k0=k0):
                    return min_tracking_error(hz, outputs, T_sched[k0:, outputs], norm, bnds)

                val, _, ro, it = _successive(plant, task, ref, k0, k0, H, solve, opts.iterations)
                count = K * len(outputs)  # the metrics average every step of the episode
                lp = val / count if norm == "l1" else float(np.sqrt(val / count))
                m = measured(ro, dt, j + 1, windows)
                metric = f"{key}_{'mae' if norm == 'l1' else 'rmse'}"
                label = who + ("" if lim is None else f"_adjacent_{lim:g}N")
                out.setdefault(label, {})[metric] = lp
                out[label][metric + "_resimulated"] = m[metric]
    return out


def front_plan(plant: PlantParams, task: TaskSpec, ref: ReferenceSchedule, j: int, cap: float,
               iterations: int = 3) -> tuple[float, int, np.ndarray, Any]:
    """The causal plan of least line MAE whose section ``j``'s MAE stays within ``cap`` [N].

    Actions are 0 before the first change of section ``j``'s reference (step ``k_s``) and free
    after it; solved by successive linearisation (at most ``iterations``), noise-free.

    Returns
    -------
    value, k_s, actions, rollout
        The LP's summed |e| over every section and step [N steps], the step instant, the optimal
        normalised actions (K - k_s, N) from it on, and their re-simulated rollout.

    Raises
    ------
    RuntimeError
        No input meets the cap (it is below the section's own bound).
    """
    n, K = plant.n_sections, task.max_steps
    T_sched, _ = ref.build(n, K, plant.dt)
    k_s = _step_index(T_sched, j)

    def solve(hz):  # the metric averages every step of the episode, so the cap is on K steps
        return min_tracking_error(hz, list(range(n)), T_sched[k_s:], "l1", caps=[(j, cap * K)])

    value, actions, ro, _ = _successive(plant, task, ref, k_s, k_s, K - k_s, solve, iterations)
    return value, k_s, actions, ro


def _tracking_front(plant, task, ref, j, caps, iterations) -> list[dict]:
    """The least line MAE at each cap on the stepped section's MAE (causal, noise-free)."""
    n, K = plant.n_sections, task.max_steps
    front = []
    for cap in caps:
        entry: dict = {"step_mae_cap": float(cap)}
        try:
            val, _, _, ro = front_plan(plant, task, ref, j, cap, iterations)
        except RuntimeError:  # below the stepped section's own bound: no controller meets the cap
            entry.update(tension_mae=None, tension_mae_resimulated=None, step_mae_resimulated=None,
                         section_mae_resimulated=None)
        else:
            e = np.abs(ro.T[1:K + 1] - ro.T_ref[:K])
            entry.update(tension_mae=val / (K * n), tension_mae_resimulated=float(e.mean()),
                         step_mae_resimulated=float(e[:, j].mean()),
                         section_mae_resimulated=[float(x) for x in e.mean(0)])
        front.append(entry)
    return front


def literal_feasibility(plant: PlantParams, task: TaskSpec, ref: ReferenceSchedule) -> dict:
    """Can torque = u_scale a~ (|a~| <= 1, no feed-forward) hold the case's references?

    Compares the feed-forward torques of every reference of the case with u_scale, then runs
    the literal env with the action that comes closest, a = clip(u_ff / u_scale).
    """
    lit = dataclasses.replace(task, action_mode="absolute", noise_std=0.0)
    from r2r_toolkit.task import LineTask

    line = LineTask(plant, lit, ref, n_envs=1)
    line.reset(np.random.default_rng(0))
    u_ff = line.u_ff[0]
    need = np.abs(u_ff).max(axis=0)
    ro = rollout(plant, lit, ref, np.clip(u_ff / lit.u_scale, -1, 1))
    steps = int(np.sum(np.isfinite(ro.reward)))
    e = ro.T[1:steps + 1] - ro.T_ref[:steps]
    return {
        "u_scale": task.u_scale, "feedforward_torque_max": need.tolist(),
        "feasible": bool(np.all(need <= task.u_scale + 1e-12)),
        "closest_action_terminated": bool(ro.terminated), "closest_action_steps": steps,
        "closest_action_final_tension": ro.T[steps].tolist(),
        "closest_action_tension_mae": float(np.mean(np.abs(e))),
    }


def compute_bounds(plant: PlantParams, task: TaskSpec, case: Any, options: BoundOptions | None = None
                   ) -> dict:
    """Every bound of a case (see docs/bounds.md).

    Parameters
    ----------
    plant, task
        The line and the MDP (residual mode: torque = u_ff(ref) + u_scale a~, |a| <= 1).
    case : mapping or DictConfig
        ``name``, ``reference`` (a schedule), ``stepped_section`` (1-based or None), ``metrics``
        (windows), ``noise`` (bool).
    options : BoundOptions

    Returns
    -------
    dict
        ``metrics``: the headline lower bound per metric name of metrics.json (causal
        controller, adjacent sections unconstrained, noise floor where there is noise);
        ``details``: every variant, with the value the optimal inputs reach when re-simulated on
        the nonlinear env (``*_resimulated``, measured with the evaluation harness's metrics).
    """
    opts = options or BoundOptions()
    if task.action_mode != "residual":
        raise ValueError(f"task.action_mode={task.action_mode!r}: bounds are computed for 'residual'")
    name, ref, sec, windows, noisy = _case_parts(case)
    n, K = plant.n_sections, task.max_steps
    T_sched, v0 = ref.build(n, K, plant.dt)
    result: dict = {"case": name, "n_sections": n, "dt": plant.dt, "u_scale": task.u_scale,
                    "ema_beta": task.ema_beta, "noise_std": task.noise_std if noisy else 0.0,
                    "stepped_section": sec, "metrics": {}, "details": {}}
    result["details"]["literal_total_torque"] = literal_feasibility(plant, task, ref)
    if noisy and task.noise_std > 0 and np.allclose(T_sched, T_sched[0]) and np.allclose(v0, v0[0]):
        nf = noise_floor(plant, task, T_sched[0], float(v0[0]), K)
        result["details"]["noise_floor"] = nf
        result["metrics"]["tension_mae"] = nf["at_hard_limit"]["tension_mae"]
        result["metrics"]["tension_rmse"] = nf["at_hard_limit"]["tension_rmse"]
        result["metrics"]["velocity_mae"] = nf["velocity_mae"]
        result["metrics"]["velocity_rmse"] = nf["velocity_rmse"]
        result["details"]["clairvoyant_noise_free"] = {"tension_mae": 0.0, "tension_rmse": 0.0}
        lo, hi = task.reward.tension_bounds  # the reward is quadratic there (no hinge)
        if task.reward.effort_signal == "smoothed" and np.all((T_sched[0] > lo) & (T_sched[0] < hi)):
            # an upper bound, so in details (metrics holds lower bounds): the LQ optimum's expected reward
            result["details"]["reward"] = reward_bound(plant, task, T_sched[0], float(v0[0]), K)
    if opts.front_step_mae and sec is None:
        from r2r_toolkit.errors import ConfigError

        raise ConfigError(f"bound.front_step_mae={list(opts.front_step_mae)}: case {name} has no stepped section "
                          "(case.stepped_section); the front is taken on a step case")
    if sec is not None:
        j = sec - 1
        k_s = _step_index(T_sched, j)
        rise = _rise_bounds(plant, task, ref, j, k_s, windows, opts)
        result["details"]["rise"] = rise
        head = rise.get("adjacent_free", {})
        result["metrics"]["rise_time"] = head.get("rise_time")
        result["metrics"]["time_to_90"] = head.get("time_to_90")
        # settling in a band narrower than 10 % of the step implies staying above 90 %; the
        # harness interpolates the band entry after the last sample outside, hence one dt less
        t90 = head.get("time_to_90")
        result["metrics"]["settling_time"] = None if t90 is None else t90 - plant.dt
        if opts.tracking:
            tr = _tracking_bounds(plant, task, ref, j, k_s, windows, opts)
            result["details"]["tracking"] = tr
            for key in ("step_mae", "step_rmse", "tension_mae", "tension_rmse"):
                result["metrics"][key] = tr["causal"][key]
        if opts.front_step_mae:
            result["details"]["tracking_front"] = _tracking_front(plant, task, ref, j, opts.front_step_mae,
                                                                  opts.iterations)
    return result


def save_bounds(result: Mapping, path: str | os.PathLike) -> None:
    """Write ``result`` as JSON atomically (temp file in the same folder, then os.replace)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".bounds-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(result, fh, indent=2, sort_keys=False)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def load_bounds(path: str | os.PathLike) -> dict:
    """Read a bounds.json; ``result["metrics"]`` maps metric names to their lower bounds."""
    with open(path) as fh:
        return json.load(fh)
