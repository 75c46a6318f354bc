"""Baselines: LQR, MPC and PI on short episodes, LQR == unconstrained MPC, bounds, floor."""

import numpy as np
import pytest

from r2r_toolkit.controllers import FeedforwardController, LQRController, MPCController, PIController
from r2r_toolkit.controllers.lqr import design
from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.evaluation import rollout
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec

TUNED = {"q_tension": 1000.0, "q_velocity": 1.0, "r": 0.1}


def _env(max_steps=100, **kw):
    return CentralisedR2REnv(max_steps=max_steps, **kw)


def _controllers(env):
    p, s = env.line.params, env.line.spec
    return [LQRController(p, s, **TUNED), LQRController(p, s, augment_ema=True, **TUNED),
            LQRController(p, s, integral=True, q_integral=100.0, **TUNED),
            MPCController(p, s, **TUNED), PIController(p, s, kp=100.0, ki=300.0, kv=30.0)]


def test_each_controller_runs_a_short_episode_in_bounds():
    env = _env(max_steps=30)
    for c in _controllers(env):
        tr = rollout(env, c, 1, 0)
        assert tr.length[0] == 30 and not tr.terminated[0], c.name
        assert np.all(np.abs(tr.action) <= 1.0)
        assert np.all(np.isfinite(tr.T))


def test_scalar_riccati_matches_closed_form():
    # one-state check of the solver path: a = 1, b = 1, q = 1, r = 1 -> p = (1 + sqrt 5) / 2
    from scipy.linalg import solve_discrete_are

    p = solve_discrete_are(np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    assert p[0, 0] == pytest.approx((1 + np.sqrt(5)) / 2)


@pytest.mark.parametrize("ema", [False, True])
def test_lqr_closed_loop_is_stable_on_the_design_model(ema):
    m = design(PlantParams(), TaskSpec(), augment_ema=ema, **TUNED)
    assert np.max(np.abs(np.linalg.eigvals(m.A - m.B @ m.K))) < 1.0


@pytest.mark.parametrize("ema", [False, True])
def test_unconstrained_mpc_equals_lqr(ema):
    env = _env()
    p, s = env.line.params, env.line.spec
    lqr = LQRController(p, s, augment_ema=ema, **TUNED)
    mpc = MPCController(p, s, augment_ema=ema, tension_bounds=None, **TUNED)
    obs, _ = env.reset(seed=3)
    for k in range(20):
        a_l, a_m = lqr.act(obs), mpc.act(obs)
        assert np.all(np.abs(a_l) < 1.0)  # bounds inactive
        np.testing.assert_allclose(a_m, a_l, atol=1e-5)
        obs, *_ = env.step(a_l + 0.05 * np.sin(k))  # excite the state a little
    assert mpc.stats()["fallbacks"] == 0


def test_mpc_respects_input_and_tension_bounds():
    env = _env(max_steps=60, reference={"tension": [30.0, 20.0, 30.0], "v0": 0.01,
                                        "steps": [{"time": 0.1, "section": 2, "value": 40.0}]})
    p, s = env.line.params, env.line.spec
    mpc = MPCController(p, s, q_tension=1e5, r=0.001, tension_bounds=(10.0, 50.0))
    obs, _ = env.reset(seed=0)
    saturated = False
    for _ in range(30):
        a = mpc.act(obs)
        assert np.all(np.abs(a) <= 1.0 + 1e-9)
        saturated |= bool(np.any(np.abs(a) > 0.999))
        # the QP's own predicted tensions stay inside the bounds
        T_pred = mpc.T_ref.value[:, None] + s.T_range * mpc.problem.variables()[0].value[:3, 1:]
        assert T_pred.min() >= 10.0 - 1e-4 and T_pred.max() <= 50.0 + 1e-4
        obs, *_ = env.step(a)
    assert saturated  # the input bound was active at least once
    assert mpc.stats()["solves"] == 30


def test_mpc_failed_solve_falls_back_to_lqr():
    env = _env()
    p, s = env.line.params, env.line.spec
    lqr = LQRController(p, s, **{**TUNED, "augment_ema": True})
    obs, _ = env.reset(seed=0)
    # an infeasible problem: tension bounds that exclude the current state
    mpc2 = MPCController(p, s, tension_bounds=(45.0, 50.0), **TUNED)
    a = mpc2.act(obs)
    np.testing.assert_allclose(a, lqr.act(obs), atol=1e-9)
    assert mpc2.stats()["fallbacks"] == 1


def test_pi_sign_raises_low_tension():
    env = _env()
    pi = PIController(env.line.params, env.line.spec, kp=10.0, ki=0.0)
    obs, _ = env.reset(seed=0)
    obs = obs.copy()
    obs[1] -= 1.0 / 40  # span 2 one newton below its reference
    obs[4 * 3 + 1] += 1.0 / 40
    a = pi.act(obs)
    assert a[1] > 0 and a[0] == 0 and a[2] == 0


def test_pi_clamping_stops_windup():
    env = _env()
    pi = PIController(env.line.params, env.line.spec, kp=100.0, ki=100.0)
    obs, _ = env.reset(seed=0)
    obs = obs.copy()
    obs[0] -= 10.0 / 40
    for _ in range(100):
        assert pi.act(obs)[0] == 1.0
    assert pi.s[0] == 0.0  # saturated from the start: nothing integrated


def test_every_controller_beats_feedforward_on_nominal():
    env = _env(max_steps=150)
    ff = rollout(env, FeedforwardController(env.line.params, env.line.spec), 2, 7)
    base = np.abs(ff.T[:, 1:] - ff.T_ref).mean()
    for c in _controllers(env):
        tr = rollout(env, c, 2, 7)
        assert np.abs(tr.T[:, 1:] - tr.T_ref).mean() < base, c.name
        assert tr.reward.sum() > ff.reward.sum(), c.name


def test_bad_parameter_is_refused():
    with pytest.raises(ValueError, match="controller.r=0.0"):
        LQRController(PlantParams(), TaskSpec(), r=0.0)
    with pytest.raises(ValueError, match="controller.kp"):
        PIController(PlantParams(), TaskSpec(), kp=-1.0)
    with pytest.raises(ValueError, match="controller.solver"):
        MPCController(PlantParams(), TaskSpec(), solver="NO_SUCH_SOLVER")
