"""Bounds: closed-form cases, never above what a controller achieves, and the CLI end to end."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from r2r_toolkit.bounds import (  # noqa: E402
    AffineHorizon,
    BoundOptions,
    compute_bounds,
    load_bounds,
    min_rise_time,
    min_time_to,
    noise_gain,
    save_bounds,
)
from r2r_toolkit.plant import PlantParams  # noqa: E402
from r2r_toolkit.task import ReferenceSchedule, ReferenceStep, TaskSpec  # noqa: E402


def _horizon(A, B, H, beta=1.0, u_scale=1.0):
    nx, nu = B.shape
    return AffineHorizon(A=np.repeat(A[None], H, 0), B=np.repeat(B[None], H, 0), c=np.zeros((H, nx)),
                         x0=np.zeros(nx), a_filt0=np.zeros(nu), beta=beta, u_scale=u_scale,
                         free=np.ones(H, bool))


def test_integrator_rise_time_matches_closed_form():
    # y_{k+1} = y_k + dt u, |u| <= 1: y rises at most dt per step, so from y_{j10-1} <= 0.1 to
    # y_{j10+D} >= 0.9 takes (D + 1) dt >= 0.8, i.e. D = ceil(0.8 / dt) - 1 = 26 at dt = 0.03.
    dt = 0.03
    hz = _horizon(np.eye(1), np.array([[dt]]), H=60)
    sol = min_rise_time(hz, 0, 0.0, 1.0, max_run_up=8)
    assert sol.steps == int(np.ceil(0.8 / dt)) - 1 == 26
    # the optimal input really rises in that many steps
    y = np.cumsum(dt * sol.actions[:, 0])
    j10 = int(np.argmax(y >= 0.1 - 1e-7))
    assert y[j10 + sol.steps] >= 0.9 - 1e-6


def test_double_integrator_time_to_target_matches_closed_form():
    # Euler double integrator from rest under u = 1: p after n steps = dt^2 n (n - 1) / 2.
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.0], [dt]])
    sol = min_time_to(_horizon(A, B, H=40), 0, 0.0, 1.0)
    n = next(n for n in range(1, 100) if dt**2 * n * (n - 1) / 2 >= 0.9)
    assert sol.steps + 1 == n  # sample j is the state after step j, i.e. after j + 1 steps


def test_ema_filter_is_part_of_the_bound():
    # Integrator behind the EMA: with a = 1 from rest, a~_k = 1 - (1 - beta)^(k + 1).
    dt, beta = 0.05, 0.3
    sol = min_time_to(_horizon(np.eye(1), np.array([[dt]]), H=60, beta=beta), 0, 0.0, 1.0)
    k = np.arange(60)
    y = dt * np.cumsum(1.0 - (1.0 - beta) ** (k + 1))
    assert sol.steps == int(np.argmax(y >= 0.9))
    unfiltered = min_time_to(_horizon(np.eye(1), np.array([[dt]]), H=60), 0, 0.0, 1.0)
    assert unfiltered.steps < sol.steps


def test_noise_gain_closed_form():
    p, t = PlantParams(), TaskSpec()
    g = noise_gain(p, t, np.full(3, 30.0), 0.01)
    c = p.dt**2 * t.u_scale * p.R / (p.J * p.L)
    assert g[0] == pytest.approx(c * (p.EA - 30.0))
    assert g[1] == pytest.approx(c * (p.EA - 30.0) * np.sqrt(2.0))


SHORT = dataclasses.replace(TaskSpec(), max_steps=120)
STEP = ReferenceSchedule(tension=(30.0, 20.0, 30.0), v0=0.01, steps=(ReferenceStep(0.2, 40.0, 2),))


@pytest.fixture(scope="module")
def short_step_bounds():
    case = {"name": "short_step", "reference": STEP, "stepped_section": 2, "noise": False}
    opts = BoundOptions(rise_horizon=70, max_run_up=25, adjacent_limits=(None,), iterations=2,
                        torque_margin=0.0)
    return compute_bounds(PlantParams(), SHORT, case, opts)


def _measure(controller_cls, task, ref, stepped, **kw):
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.evaluation.metrics import episode_metrics
    from r2r_toolkit.evaluation.rollout import rollout

    plant = PlantParams()
    env = CentralisedR2REnv(plant=plant, task=task, reference=ref)
    tr = rollout(env, controller_cls(plant, task, **kw), 1, 7)
    return episode_metrics(tr, 0, stepped)


def _controllers():
    from r2r_toolkit.controllers import FeedforwardController

    out = [(FeedforwardController, {})]
    try:
        from r2r_toolkit.controllers.lqr import LQRController
    except ImportError:  # pragma: no cover - the LQR lands separately
        return out
    return out + [(LQRController, {}), (LQRController, {"q_tension": 100.0, "r": 0.01})]


@pytest.mark.parametrize("k", range(3))
def test_step_bounds_never_exceed_a_controller(short_step_bounds, k):
    ctrls = _controllers()
    if k >= len(ctrls):
        pytest.skip("LQR not available")
    cls, kw = ctrls[k]
    m = _measure(cls, dataclasses.replace(SHORT, noise_std=0.0), STEP, 2, **kw)
    b = short_step_bounds["metrics"]
    for key in ("step_mae", "step_rmse", "tension_mae", "tension_rmse"):
        assert b[key] <= m[key] + 1e-9, key
    if np.isfinite(m["rise_time"]):
        assert b["rise_time"] <= m["rise_time"] + 1e-9
    clair = short_step_bounds["details"]["tracking"]["clairvoyant"]
    assert clair["step_mae"] <= b["step_mae"] + 1e-9


def test_step_bound_is_reached_on_the_nonlinear_env(short_step_bounds):
    rise = short_step_bounds["details"]["rise"]["adjacent_free"]
    # the LP optimum re-simulated on the nonlinear env: within one step of the bound
    assert rise["rise_time"] <= rise["rise_time_resimulated"] <= rise["rise_time"] + 2 * 0.01 + 1e-9
    tr = short_step_bounds["details"]["tracking"]["causal"]
    assert tr["step_mae_resimulated"] == pytest.approx(tr["step_mae"], rel=1e-3)


def test_nominal_noise_floor_below_lqr_and_literal_infeasible(tmp_path):
    from r2r_toolkit.controllers.lqr import LQRController

    nominal = ReferenceSchedule(tension=30.0, v0=0.01)
    task = dataclasses.replace(TaskSpec(), max_steps=100)
    res = compute_bounds(PlantParams(), task, {"name": "nominal", "reference": nominal})
    m = _measure(LQRController, task, nominal, None)
    assert 0 < res["metrics"]["tension_mae"] <= m["tension_mae"]
    assert 0 < res["metrics"]["tension_rmse"] <= m["tension_rmse"]
    lit = res["details"]["literal_total_torque"]
    assert not lit["feasible"] and max(lit["feedforward_torque_max"]) > 2.0
    save_bounds(res, tmp_path / "b.json")
    assert load_bounds(tmp_path / "b.json")["metrics"] == pytest.approx(res["metrics"])


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "r2r_cli.main", "bound", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_cli_end_to_end(tmp_path):
    out = tmp_path / "run"
    r = _cli("case=step", "plant=three_section", f"hydra.run.dir={out}", "task.max_steps=80",
             "case.reference.steps.0.time=0.2", "bound.tracking=false", "bound.rise_horizon=58",
             "bound.max_run_up=20", "bound.adjacent_limits=[null]", "bound.torque_margin=0",
             "bound.iterations=1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "bounds.json").read_text())
    assert {"rise_time", "time_to_90"} <= set(data["metrics"])
    assert data["metrics"]["rise_time"] > 0.1
    assert "rise_time 10-90" in r.stdout


@pytest.mark.parametrize("args", [("case=nosuch",), ("bound.iterations=0",), ("bound.nosuch=1",)])
def test_cli_bad_input_exits_2(tmp_path, args):
    r = _cli(*args, f"hydra.run.dir={tmp_path / 'x'}", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and r.stderr.startswith("error:")


def test_a_mismatch_case_is_refused_by_the_library_not_bounded_on_the_design_line():
    """compute_bounds itself refuses a case whose simulated line differs from the design line."""
    from r2r_toolkit.errors import ConfigError

    case = {"name": "stiffer", "reference": ReferenceSchedule(tension=30.0, v0=0.01), "line": {"scale": {"E": 1.3}}}
    with pytest.raises(ConfigError, match=r"case\.line\.scale"):
        compute_bounds(PlantParams(), SHORT, case)


def test_tracking_front_is_a_bound_at_a_controllers_own_step_error():
    """The least line MAE at a cap on the stepped section's MAE: never above a controller that meets
    the cap, equal to the unconstrained bound when the cap is loose, higher where the cap binds, and
    none below the section's own bound."""
    from r2r_toolkit.bounds.report import render_text
    from r2r_toolkit.controllers.lqr import LQRController

    task = dataclasses.replace(SHORT, noise_std=0.0)
    lqr = _measure(LQRController, task, STEP, 2)
    case = {"name": "short_step", "reference": STEP, "stepped_section": 2, "noise": False}

    def bounds(*caps):
        opts = BoundOptions(rise_horizon=70, max_run_up=25, adjacent_limits=(None,), iterations=2,
                            torque_margin=0.0, front_step_mae=caps)
        return compute_bounds(PlantParams(), task, case, opts)

    res = bounds(100.0, lqr["step_mae"])
    loose, at_lqr = res["details"]["tracking_front"]
    line, step = res["metrics"]["tension_mae"], res["metrics"]["step_mae"]
    assert loose["tension_mae"] == pytest.approx(line, rel=1e-6)
    assert line * (1 - 1e-6) <= at_lqr["tension_mae"] <= lqr["tension_mae"] + 1e-9  # the LQR meets its own cap
    assert loose["step_mae_resimulated"] > step * 1.05  # the line's optimum gives up some of the stepped section
    mid = 0.5 * (step + loose["step_mae_resimulated"])
    binding, impossible = bounds(mid, 0.5 * step)["details"]["tracking_front"]
    assert binding["tension_mae"] > line * (1 + 1e-4)
    for e in (loose, at_lqr, binding):
        assert e["step_mae_resimulated"] <= e["step_mae_cap"] * 1.01
        assert np.mean(e["section_mae_resimulated"]) == pytest.approx(e["tension_mae_resimulated"])
        assert e["tension_mae_resimulated"] == pytest.approx(e["tension_mae"], rel=1e-2)
    assert impossible["tension_mae"] is None and impossible["section_mae_resimulated"] is None
    assert "stepped section's MAE <= " in render_text(res)


def _short_step_horizon(H=None):
    from r2r_toolkit.bounds.trajectory import horizon_about, rollout

    plant = PlantParams()
    K, N = SHORT.max_steps, plant.n_sections
    k_s = 20
    ro = rollout(plant, SHORT, STEP, np.zeros((K, N)))
    return horizon_about(plant, SHORT, ro, k_s, k_s, K - k_s if H is None else H)


def test_rise_search_equals_exhaustive_scan_over_every_run_up():
    # the pruned search (longest run-up first, blocks ruled out by one LP) finds the least D
    # over every j10 the horizon allows, as bisecting D at every j10 does
    from r2r_toolkit.bounds.rise import BIG, _Feasibility

    hz = _short_step_horizon(70)
    sol = min_rise_time(hz, 1, 20.0, 40.0)
    lp = _Feasibility(hz, 1, 1.0, ())
    H = hz.H

    def feas(j, D):
        lb, ub = np.full(H, -BIG), np.full(H, BIG)
        ub[:j] = 22.0
        lb[j + D:] = 38.0
        return lp(lb, ub) is not None

    best = None
    for j in range(H - 1):
        if not feas(j, H - 1 - j):
            continue
        d = next(d for d in range(1, H - j) if feas(j, d))
        best = d if best is None else min(best, d)
    assert sol.steps == best
    assert sol.n_lp < 3 * H  # far fewer than one bisection per run-up


def test_rise_bound_covers_every_run_up_by_default():
    # the default searches every run-up to the end of the episode: its bound is no higher than
    # the one with any explicit run-up limit and horizon, and no higher than what its own input
    # reaches on the nonlinear env (a run-up limit of 60 steps gave 0.31 s on the paper's case
    # while a longer run-up reached 0.28 s re-simulated)
    case = {"name": "short_step", "reference": STEP, "stepped_section": 2, "noise": False}
    kw = dict(adjacent_limits=(None,), iterations=2, torque_margin=0.0, tracking=False)
    full = compute_bounds(PlantParams(), SHORT, case, BoundOptions(**kw))
    rise = full["details"]["rise"]["adjacent_free"]
    assert rise["covers_episode"] and rise["horizon_steps"] == 100
    assert full["metrics"]["rise_time"] <= rise["rise_time_resimulated"] + 1e-9
    for run_up, horizon in ((10, 60), (40, 100), (98, 100)):
        part = compute_bounds(PlantParams(), SHORT, case, BoundOptions(max_run_up=run_up, rise_horizon=horizon, **kw))
        e = part["details"]["rise"]["adjacent_free"]
        assert not e["covers_episode"]
        assert full["metrics"]["rise_time"] <= e["rise_time"] + 1e-9, (run_up, horizon)
        assert full["metrics"]["rise_time"] <= e["rise_time_resimulated"] + 1e-9, (run_up, horizon)


# ---------------------------------------------------------------- the reward bound and the reward-weighted LQR
def _linear_law_episodes(K_law, task, n_episodes: int, seed: int) -> np.ndarray:
    """Episode rewards of ``a = clip(-K z)`` on the nonlinear batched line at the nominal reference."""
    from r2r_toolkit.task.line_task import LineTask

    plant = PlantParams()
    line = LineTask(plant, task, ReferenceSchedule(tension=30.0, v0=0.01), n_envs=n_episodes)
    line.reset(np.random.default_rng(seed))
    total = np.zeros(n_episodes)
    for _ in range(task.max_steps):
        k = np.minimum(line.k, task.max_steps - 1)
        rows = np.arange(n_episodes)
        z = np.concatenate([(line.T - line.T_ref[rows, k]) / task.T_range,
                            (line.v - line.v_ref[rows, k]) / task.v_range, line.a_filt], axis=1)
        total += line.step(np.clip(-z @ K_law.T, -1.0, 1.0)).reward
    return total


def test_reward_weights_are_the_envs_reward_to_second_order():
    """One step of the nonlinear line from a small deviation: -reward + success equals the LQ stage cost."""
    from r2r_toolkit.bounds.reward import reward_design
    from r2r_toolkit.controllers.lqr import reward_weights
    from r2r_toolkit.task.line_task import LineTask

    plant, task = PlantParams(), dataclasses.replace(TaskSpec(), noise_std=0.0)
    m = reward_design(plant, task, np.full(3, 30.0), 0.01)
    Q, R, S = reward_weights(task, m.A, m.B, 3)
    rng = np.random.default_rng(3)
    line = LineTask(plant, task, ReferenceSchedule(tension=30.0, v0=0.01), n_envs=8)
    line.reset(rng)
    z = np.concatenate([rng.normal(0, 1e-4, (8, 3)), rng.normal(0, 1e-3, (8, 3)), rng.normal(0, 0.02, (8, 3))], 1)
    a = rng.normal(0, 0.02, (8, 3))
    line.T = line.T + z[:, :3] * task.T_range
    line.v = line.v + z[:, 3:6] * task.v_range
    line.a_filt = z[:, 6:].copy()
    cost = max_success_per_step(task) - line.step(a).reward
    lq = np.einsum("bi,ij,bj->b", z, Q, z) + 2 * np.einsum("bi,ij,bj->b", z, S, a) + np.einsum("bi,ij,bj->b", a, R, a)
    assert cost == pytest.approx(lq, rel=1e-3)


def max_success_per_step(task) -> float:
    return task.reward.scale * task.reward.w_succ


def test_reward_bound_is_above_every_linear_law_and_the_optimum_reaches_it():
    from r2r_toolkit.bounds.reward import linear_law_reward, reward_bound, reward_design
    from r2r_toolkit.controllers.lqr import design

    plant, task = PlantParams(), dataclasses.replace(TaskSpec(), max_steps=200)
    T = np.full(3, 30.0)
    b = reward_bound(plant, task, T, 0.01)
    opt = reward_design(plant, task, T, 0.01)
    tuned = np.c_[design(plant, task, q_tension=1e4, q_velocity=1.0, r=0.1).K, np.zeros((3, 3))]
    assert b["episode_reward"] >= b["stationary_law_reward"] > linear_law_reward(plant, task, tuned, T, 0.01)
    rng = np.random.default_rng(0)
    for _ in range(5):  # any other gain near the optimum does worse
        K = opt.K * (1 + 0.2 * rng.standard_normal(opt.K.shape))
        assert linear_law_reward(plant, task, K, T, 0.01) < b["episode_reward"]
    # the expectation is what the nonlinear line gives: mean of 400 episodes within 4 standard errors
    ep = _linear_law_episodes(opt.K, task, 400, seed=11)
    se = ep.std(ddof=1) / np.sqrt(len(ep))
    assert abs(ep.mean() - b["stationary_law_reward"]) < 4 * se
    assert se < 1e-4  # the check resolves the 1e-4 differences it is used for


def test_reward_weighted_lqr_beats_the_tuned_lqr_on_expected_reward_and_in_the_env():
    from r2r_toolkit.controllers.lqr import LQRController

    task = dataclasses.replace(TaskSpec(), max_steps=200)
    plant, ref = PlantParams(), ReferenceSchedule(tension=30.0, v0=0.01)
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.evaluation.rollout import rollout

    rewards = {}
    for name, kw in (("tuned", dict(q_tension=1e4, q_velocity=1.0, r=0.1)), ("reward", dict(augment_ema=True, cost="reward"))):
        env = CentralisedR2REnv(plant=plant, task=task, reference=ref)
        tr = rollout(env, LQRController(plant, task, **kw), 16, 5)  # the same 16 noise draws for both
        rewards[name] = np.nansum(tr.reward, axis=1)
    assert np.mean(rewards["reward"]) > np.mean(rewards["tuned"])


@pytest.mark.parametrize("kw, match", [({"cost": "loss"}, "controller.cost='loss'"),
                                       ({"cost": "reward"}, "augment_ema=true"),
                                       ({"cost": "reward", "augment_ema": True, "integral": True}, "integral=false")])
def test_reward_cost_bad_input(kw, match):
    from r2r_toolkit.controllers.lqr import LQRController

    with pytest.raises(ValueError, match=match):
        LQRController(PlantParams(), TaskSpec(), **kw)


def test_nominal_bounds_carry_the_reward_bound():
    task = dataclasses.replace(TaskSpec(), max_steps=100)
    res = compute_bounds(PlantParams(), task, {"name": "nominal", "reference": ReferenceSchedule(tension=30.0, v0=0.01)})
    rb = res["details"]["reward"]
    assert 0 < rb["expected_cost"] and rb["episode_reward"] == pytest.approx(1.0 - rb["expected_cost"])
    from r2r_toolkit.bounds.report import render_text

    assert "episode_reward, expected, upper bound" in render_text(res)


def test_the_plan_tracker_reaches_the_front_noise_free():
    """tools/plan_track.py: noise-free on the design line, the tracked plan is the front's optimum at
    its cap (below the LQR's line MAE at the LQR's own stepped-section MAE), made once for all episodes."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from plan_track import PlanTracker, section_errors, tuned_lqr

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    cfg = compose("eval", ["case=step", "task.max_steps=120", "case.reference.steps.1.time=0.2", "case.noise=false",
                           "case.n_episodes=2"])
    plant, task = plant_from_cfg(cfg.plant), dataclasses.replace(task_from_cfg(cfg.task), noise_std=0.0)
    lqr = section_errors(cfg, {"lqr": tuned_lqr(cfg, plant, task)})["lqr"]
    cap = float(lqr[1])
    tracker = PlanTracker(plant, task, 0.01, cap)
    errs = section_errors(cfg, {"plan": tracker, "open": PlanTracker(plant, task, 0.01, cap, feedback=False)})
    assert tracker.plans_made == 1
    np.testing.assert_allclose(errs["plan"], errs["open"], rtol=1e-6, atol=1e-9)  # on the plan, no feedback acts
    assert errs["plan"][1] <= cap * 1.01
    assert errs["plan"].mean() < lqr.mean() * (1 - 1e-3)
    case = {"name": "short_step", "reference": STEP, "stepped_section": 2, "noise": False}
    opts = BoundOptions(rise_horizon=70, max_run_up=25, adjacent_limits=(None,), iterations=2, torque_margin=0.0,
                        tracking=False, front_step_mae=(cap,))
    front = compute_bounds(PlantParams(), task, case, opts)["details"]["tracking_front"][0]
    assert errs["plan"].mean() == pytest.approx(front["tension_mae_resimulated"], rel=2e-3)


def test_the_absolute_error_mpc_beats_the_lqr_on_the_line_mae_and_not_the_bound():
    """tools/abs_mpc.py, noise-free on a short step: its line MAE is below the tuned LQR's (it
    minimises that metric's own cost) and not below the causal bound; its stepped sections weigh
    step_weight only after their reference has changed."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from abs_mpc import AbsErrorMPC
    from plan_track import section_errors, tuned_lqr, tuned_lqr_weights

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    cfg = compose("eval", ["case=step", "task.max_steps=120", "case.reference.steps.1.time=0.2", "case.noise=false",
                           "case.n_episodes=1"])
    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    mpc = AbsErrorMPC(plant, task, step_weight=1.0, horizon=30, **tuned_lqr_weights())
    errs = section_errors(cfg, {"lqr": tuned_lqr(cfg, plant, task), "mpc": mpc})
    case = {"name": "short_step", "reference": STEP, "stepped_section": 2, "noise": False}
    opts = BoundOptions(rise_horizon=70, max_run_up=25, adjacent_limits=(None,), iterations=2, torque_margin=0.0)
    bound = compute_bounds(PlantParams(), dataclasses.replace(task, noise_std=0.0), case, opts)["metrics"]["tension_mae"]
    assert bound * (1 - 1e-3) <= errs["mpc"].mean() < errs["lqr"].mean() * (1 - 1e-3)
    assert mpc.stats()["fallbacks"] == 0

    tilted = AbsErrorMPC(plant, task, step_weight=1.5, horizon=5, **tuned_lqr_weights())
    from r2r_toolkit.evaluation.harness import case_env

    env, _, _ = case_env(cfg)
    obs, _ = env.reset(seed=0)
    tilted.reset()
    weights = []
    for _ in range(25):
        a = tilted.act(obs)
        weights.append(tilted.problem_for(tilted.model).section_w.value.copy())
        obs, *_ = env.step(a)
    np.testing.assert_array_equal(weights[0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(weights[-1], [1.0, 1.5, 1.0])  # the step at 0.2 s: section 2
