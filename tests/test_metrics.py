"""Metric functions against hand-computed signals, and identical noise across controllers."""

import numpy as np
import pytest

from r2r_toolkit.controllers import FeedforwardController, LQRController
from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.evaluation import episode_seed, rollout
from r2r_toolkit.evaluation.metrics import (
    episode_metrics,
    mae,
    overshoot_pct,
    rise_time,
    rmse,
    settling_time,
    smoothness,
    summarise,
)


def test_first_order_step_rise_and_settling():
    tau = 0.3
    t = np.linspace(0, 5, 50001)
    y = 1 - np.exp(-t / tau)
    assert rise_time(t, y, 0.0, 1.0) == pytest.approx(tau * np.log(9), rel=1e-6)
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(tau * np.log(50), rel=1e-6)
    assert overshoot_pct(y, 0.0, 1.0) == 0.0


def test_delayed_downward_step_and_overshoot():
    t = np.arange(0, 3, 0.001)
    ts, tau = 1.0, 0.1
    y = np.where(t < ts, 40.0, 40.0 - 20.0 * (1 - np.exp(-(t - ts) / tau)))
    assert rise_time(t, y, 40.0, 20.0, t_step=ts) == pytest.approx(tau * np.log(9), rel=1e-3)
    # second-order underdamped: overshoot exp(-pi zeta / sqrt(1 - zeta^2))
    zeta, wn = 0.3, 20.0
    wd = wn * np.sqrt(1 - zeta ** 2)
    s = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    expected = 100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2))
    assert overshoot_pct(s, 0.0, 1.0) == pytest.approx(expected, rel=1e-3)


def test_settling_nan_when_not_settled_and_zero_when_never_left():
    t = np.arange(10) * 0.1
    assert np.isnan(settling_time(t, np.ones(10), 0.0, 0.1))
    assert settling_time(t, np.full(10, 0.05), 0.0, 0.1) == 0.0


def test_errors_and_smoothness_by_hand():
    e = np.array([3.0, -4.0])
    assert mae(e) == 3.5 and rmse(e) == pytest.approx(np.sqrt(12.5))
    u = np.array([[0.0], [1.0], [3.0], [6.0]])  # du = 1, 2, 3 -> var 2/3
    assert smoothness(u) == pytest.approx(2.0 / 3.0)


def test_summary_mean_std_ignores_nan():
    s = summarise([{"a": 1.0}, {"a": 3.0}, {"a": float("nan")}])
    assert s["a"] == {"mean": 2.0, "std": 1.0, "n": 2}


def test_identical_initial_states_and_noise_across_controllers():
    env = CentralisedR2REnv(max_steps=40)
    p, s = env.line.params, env.line.spec
    runs = []
    for c in (FeedforwardController(p, s), LQRController(p, s, q_tension=1000.0, r=0.1)):
        tr = rollout(env, c, 3, 11)
        noises = []
        for e in range(3):
            env.reset(seed=int(tr.seeds[e]))
            noises.append(env.line.noise[0].copy())
        runs.append((tr, np.array(noises)))
    (a, na), (b, nb) = runs
    np.testing.assert_array_equal(a.seeds, b.seeds)
    np.testing.assert_array_equal(a.T[:, 0], b.T[:, 0])
    np.testing.assert_array_equal(na, nb)
    # the torque minus the controller's filtered action is feed-forward + noise: identical too
    ra = a.torque - s.u_scale * a.applied
    rb = b.torque - s.u_scale * b.applied
    np.testing.assert_allclose(ra, rb, atol=1e-12)
    assert not np.allclose(a.action, b.action)
    assert episode_seed(11, 0) != episode_seed(11, 1) and episode_seed(11, 0) == episode_seed(11, 0)


def test_episode_metrics_on_a_step_rollout():
    ref = {"tension": 30.0, "v0": 0.01, "steps": [{"time": 0.0, "section": 2, "value": 20.0},
                                                  {"time": 0.5, "section": 2, "value": 40.0}]}
    env = CentralisedR2REnv(max_steps=200, reference=ref, noise_std=0.0)
    tr = rollout(env, LQRController(env.line.params, env.line.spec, q_tension=1000.0, r=0.1), 1, 0)
    m = episode_metrics(tr, 0, stepped_section=2)
    assert m["tension_mae"] > 0 and m["step_mae"] > m["tension_mae_s1"]
    assert 0 < m["rise_time"] < 1.5 and m["overshoot_pct"] >= 0
    assert m["adjacent_max_deviation"] > 0
    e = tr.T[0, 1:, 1] - tr.T_ref[0, :, 1]
    assert m["step_mae"] == pytest.approx(np.abs(e).mean())
    assert m["episode_reward"] == pytest.approx(tr.reward[0].sum())


def _synthetic(T: np.ndarray, T_ref: np.ndarray, dt: float = 0.01):
    """A Trajectories with the given tensions (K+1, N) and references (K, N), one episode."""
    from r2r_toolkit.evaluation.rollout import Trajectories

    K, N = T_ref.shape
    z = np.zeros((1, K, N))
    return Trajectories("x", dt, T[None], np.zeros((1, K + 1, N)), T_ref[None], z, z, z, z, np.zeros((1, K)),
                        np.array([K]), np.array([False]), np.zeros((1, K)), np.array([0]))


def test_section_metrics_by_hand():
    K = 100
    T_ref = np.full((K, 2), 30.0)
    T_ref[50:, 0] = 40.0  # section 1 steps 30 -> 40 N at t = 0.5 s
    T = np.full((K + 1, 2), 30.0)
    T[51:61, 0] = 35.0    # halfway for 0.1 s, then on target
    T[61:, 0] = 40.0
    T[51:56, 1] = 29.0    # section 2 disturbed by 1 N for 0.05 s
    T[80:, 1] = 30.1      # and left 0.1 N off at the end
    m = episode_metrics(_synthetic(T, T_ref), 0, None, {"settling_band_pct": 2.0})
    # band 2 % of the 10 N step = 0.2 N for both sections; the last sample outside it is t = 0.60 s
    # (5 N off, section 1) and 0.55 s (1 N off, section 2), the entry interpolated to the next one
    assert m["settling_time_s1"] == pytest.approx(0.10 + 0.01 * (5 - 0.2) / 5, abs=1e-9)
    assert m["settling_time_s2"] == pytest.approx(0.05 + 0.01 * (1 - 0.2) / 1, abs=1e-9)
    assert m["steady_state_error_s1"] == pytest.approx(0.0)
    assert m["steady_state_error_s2"] == pytest.approx(0.1)  # last 20 steps, all 0.1 N off
    assert m["min_tension_s1"] == 30.0 and m["max_tension_s1"] == 40.0 and m["min_tension_s2"] == 29.0
    # band 2 % of the final value: 0.8 N (section 1) and 0.6 N (section 2: 1 N outside, 0.1 N inside)
    f = episode_metrics(_synthetic(T, T_ref), 0, None, {"settling_band": "final"})
    assert f["settling_time_s1"] == pytest.approx(0.10 + 0.01 * (5 - 0.8) / 5, abs=1e-9)
    assert f["settling_time_s2"] == pytest.approx(0.05 + 0.01 * (1 - 0.6) / 1, abs=1e-9)
    # a 0.05 % band (5 mN) leaves section 2's final 0.1 N offset outside: not settled
    assert np.isnan(episode_metrics(_synthetic(T, T_ref), 0, None, {"settling_band_pct": 0.05})["settling_time_s2"])


def test_section_settling_nan_without_a_step_and_bad_band_refused():
    T_ref = np.full((50, 2), 30.0)
    T = np.full((51, 2), 30.0)
    m = episode_metrics(_synthetic(T, T_ref), 0)
    assert np.isnan(m["settling_time_s1"])  # a "step" band needs a step to size it
    assert episode_metrics(_synthetic(T, T_ref), 0, None, {"settling_band": "final"})["settling_time_s1"] == 0.0
    with pytest.raises(ValueError, match="settling_band='x'"):
        episode_metrics(_synthetic(T, T_ref), 0, None, {"settling_band": "x"})
