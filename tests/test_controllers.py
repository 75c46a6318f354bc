"""Baselines: LQR, MPC and PI on short episodes, LQR == unconstrained MPC, bounds, floor."""

import numpy as np
import pytest

from r2r_toolkit.controllers import (
    CvxpyMPCController,
    FeedforwardController,
    KnownSchedule,
    LQRController,
    MPCController,
    PIController,
)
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


@pytest.mark.parametrize("ema,integral", [(False, False), (True, False), (False, True)])
def test_design_solves_its_riccati_equation_and_gain(ema, integral):
    # our design's P and K satisfy the DARE and the optimal-gain formula of the model it built
    m = design(PlantParams(), TaskSpec(), augment_ema=ema, integral=integral, q_integral=10.0, **TUNED)
    A, B, Q, R, P = m.A, m.B, m.Q, m.R, m.P
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    residual = A.T @ P @ A - P - A.T @ P @ B @ K + Q
    assert np.abs(residual).max() <= 1e-8 * np.abs(P).max()
    np.testing.assert_allclose(m.K, K, rtol=1e-10, atol=1e-12)
    assert m.A.shape[0] == 6 + 3 * ema + 3 * integral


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
    mpc = CvxpyMPCController(p, s, q_tension=1e5, r=0.001, tension_bounds=(10.0, 50.0))
    obs, _ = env.reset(seed=0)
    saturated = False
    for _ in range(30):
        a = mpc.act(obs)
        assert np.all(np.abs(a) <= 1.0 + 1e-9)
        saturated |= bool(np.any(np.abs(a) > 0.999))
        # the QP's own predicted tensions stay inside the bounds
        prob = mpc.problem_for(mpc.model)
        T_pred = prob.T_ref.value[:, None] + s.T_range * prob.Z.value[:3, 1:]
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
    for cls in (MPCController, CvxpyMPCController):
        mpc2 = cls(p, s, tension_bounds=(45.0, 50.0), **TUNED)
        a = mpc2.act(obs)
        np.testing.assert_allclose(a, lqr.act(obs), atol=1e-9)
        assert mpc2.stats()["fallbacks"] == 1, cls.__name__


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
        CvxpyMPCController(PlantParams(), TaskSpec(), solver="NO_SUCH_SOLVER")
    with pytest.raises(ValueError, match="controller.design_point='x'"):
        MPCController(PlantParams(), TaskSpec(), design_point="x")
    with pytest.raises(ValueError, match="controller.preview=true"):
        MPCController(PlantParams(), TaskSpec(), preview=True, integral=True)


MPC_TUNED = {"q_tension": 1e4, "q_velocity": 1.0, "r": 0.1, "augment_ema": True}
STEP_REF = {"tension": 30.0, "v0": 0.01, "steps": [{"time": 0.0, "section": 2, "value": 20.0},
                                                  {"time": 0.5, "section": 2, "value": 40.0}]}


def _schedule(env) -> KnownSchedule:
    line = env.line
    return KnownSchedule(line.T_ref[0].copy(), line.v_ref[0].copy(), line.u_ff[0].copy(), line.v0[0].copy())


@pytest.mark.parametrize("reference,bounds,preview", [
    (None, (10.0, 50.0), False), (STEP_REF, (10.0, 50.0), False), (STEP_REF, None, False),
    (STEP_REF, (10.0, 50.0), True), (STEP_REF, (19.0, 41.0), False)])
def test_fast_mpc_gives_the_cvxpy_answer_on_every_step(reference, bounds, preview):
    # one controller drives, both answer the same observations over a whole episode
    env = _env(max_steps=500, **({"reference": reference} if reference else {}))
    p, s = env.line.params, env.line.spec
    fast = MPCController(p, s, tension_bounds=bounds, preview=preview, **MPC_TUNED)
    ref = CvxpyMPCController(p, s, tension_bounds=bounds, preview=preview, **MPC_TUNED)
    obs, _ = env.reset(seed=5)
    for c in (fast, ref):
        c.reset()
        c.set_schedule(_schedule(env))
    worst = 0.0
    for _ in range(500):
        a = fast.act(obs)
        worst = max(worst, float(np.abs(a - ref.act(obs)).max()))
        obs, _, term, trunc, _ = env.step(a)
        assert not term
    assert worst <= 1e-6
    st = fast.stats()
    assert st["fallbacks"] == 0 and ref.stats()["unpolished"] == 0
    if reference is None:
        assert st["unconstrained"] == 500  # nominal: no bound ever active
    else:
        assert st["unconstrained"] < 480  # the step saturates the rollers: the QP path is exercised


def test_fast_and_cvxpy_mpc_score_the_same_in_closed_loop():
    from r2r_toolkit.evaluation.metrics import episode_metrics

    env = _env(max_steps=500, reference=STEP_REF)
    p, s = env.line.params, env.line.spec
    trs = [rollout(env, c(p, s, **MPC_TUNED), 1, 11) for c in (MPCController, CvxpyMPCController)]
    assert np.nanmax(np.abs(trs[0].action - trs[1].action)) < 1e-4  # round-off, amplified by the loop gain
    m0, m1 = (episode_metrics(t, 0, 2) for t in trs)
    for key in ("tension_mae", "step_mae", "rise_time", "settling_time"):
        assert m0[key] == pytest.approx(m1[key], rel=1e-6, abs=1e-9), key


def test_unconstrained_optimum_is_the_lqr_rollout():
    from r2r_toolkit.controllers.mpc_qp import CondensedQP

    m = design(PlantParams(), TaskSpec(), **MPC_TUNED)
    qp = CondensedQP(m, 10, 40.0, None)
    z = np.random.default_rng(0).normal(size=m.A.shape[0]) * 1e-3
    U = qp.unconstrained(qp.free_response(z)).reshape(10, 3)
    for k in range(10):  # a_k = -K z_k along the prediction: the Riccati terminal cost makes it so
        np.testing.assert_allclose(U[k], -m.K @ z, atol=1e-9)
        z = m.A @ z + m.B @ U[k]


def test_design_point_reference_is_the_true_jacobian():
    from r2r_toolkit.plant import discretize, linearize
    from r2r_toolkit.plant.steady_state import steady_state_velocity

    plant = PlantParams(n_sections=6)
    spec = TaskSpec()
    T_ref = np.array([28.0, 36.0, 20.0, 40.0, 24.0, 32.0])
    v_ref = steady_state_velocity(plant, T_ref, 0.01)
    env = CentralisedR2REnv(plant=plant, reference={"tension": T_ref.tolist(), "v0": 0.01})
    obs, _ = env.reset(seed=0)
    S = np.diag(np.r_[np.full(6, 1 / spec.T_range), np.full(6, 1 / spec.v_range)])
    true_A = S @ discretize(linearize(plant, T_ref, v_ref, 0.01), plant.dt).A @ np.linalg.inv(S)
    at_ref, nominal = (LQRController(plant, spec, design_point=dp, **TUNED) for dp in ("reference", "nominal"))
    for c in (at_ref, nominal):
        c.act(obs)
    assert np.abs(at_ref.model.A - true_A).max() < 1e-9
    assert np.abs(nominal.model.A - true_A).max() > 1e-5  # (EA - T) / L and v / L terms at 30 N, not at T_ref
    assert at_ref.redesigns == 1
    at_ref.act(obs)
    assert at_ref.redesigns == 1  # cached per reference


def test_preview_acts_before_the_step_and_beats_the_causal_mpc():
    from r2r_toolkit.evaluation.metrics import episode_metrics

    env = _env(max_steps=100, reference=STEP_REF)
    p, s = env.line.params, env.line.spec
    causal = rollout(env, MPCController(p, s, **MPC_TUNED), 1, 3)
    prev = rollout(env, MPCController(p, s, preview=True, **MPC_TUNED), 1, 3)
    k = 45  # 0.05 s before the step at 0.5 s: only preview knows it is coming
    assert np.abs(prev.action[0, k] - causal.action[0, k]).max() > 0.05
    assert episode_metrics(prev, 0, 2)["step_mae"] < episode_metrics(causal, 0, 2)["step_mae"]
