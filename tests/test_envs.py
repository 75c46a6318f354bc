"""The environments: off-the-shelf checkers, the paper's MDP, determinism and safety."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import r2r_toolkit
from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.task import ActionError, ReferenceDistribution, ReferenceSchedule, ReferenceStep

SIZES = [1, 2, 3, 6, 8]


@pytest.mark.parametrize("n", SIZES)
def test_pettingzoo_checkers(n):
    parallel_api_test(r2r_toolkit.parallel_env(n_sections=n), num_cycles=600)
    parallel_seed_test(lambda: r2r_toolkit.parallel_env(n_sections=n))


@pytest.mark.parametrize("n", SIZES)
def test_gymnasium_and_sb3_checkers(n):
    env = gym.make("R2R-v0", n_sections=n)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(CentralisedR2REnv(n_sections=n))


def test_registered_env_is_the_papers():
    env = gym.make("R2R-v0")
    assert env.spec.max_episode_steps == 500
    assert env.observation_space.shape == (22,)
    assert env.action_space.shape == (3,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)


def test_pettingzoo_aec_factory():
    from pettingzoo.test import api_test

    api_test(r2r_toolkit.env(n_sections=3), num_cycles=50)


def test_observation_layout_and_start_at_equilibrium():
    env = CentralisedR2REnv()
    obs, _ = env.reset(seed=0)
    n = 3
    T = obs[:n] * 40 + 30
    v = obs[n:2 * n] * 0.02 + 0.01
    np.testing.assert_allclose(T, 30.0, atol=1e-5)
    np.testing.assert_allclose(v, 0.01 * 2400 / 2370, atol=1e-8)
    np.testing.assert_allclose(obs[4 * n:6 * n], 0.0, atol=1e-6)  # no error at the start
    assert obs[-1] == 0.0
    obs, *_ = env.step(np.zeros(3, np.float32))
    assert obs[-1] == pytest.approx(1 / 500)


def test_noise_free_zero_residual_holds_equilibrium_with_max_reward():
    env = CentralisedR2REnv(noise_std=0.0)
    env.reset(seed=0)
    total = 0.0
    for _ in range(500):
        obs, r, term, trunc, info = env.step(np.zeros(3, np.float32))
        total += r
        assert info["success"]
    assert trunc and not term
    assert total == pytest.approx(5.0)  # 500 steps x lambda * w_succ


def test_literal_absolute_action_cannot_hold_nominal():
    """torque = a * u_scale with u_scale = 2 N m: even full torque on every roller (a = 1)
    cannot hold 30 N; the line decelerates and the tensions collapse."""
    env = CentralisedR2REnv(action_mode="absolute", noise_std=0.0)
    env.reset(seed=0)
    for _ in range(500):
        obs, r, term, trunc, info = env.step(np.ones(3, np.float32))
        if term or trunc:
            break
    T = obs[:3] * 40 + 30
    assert term or np.max(np.abs(T - 30)) > 5.0
    # and the residual reading holds it with zero action
    env2 = CentralisedR2REnv(noise_std=0.0)
    env2.reset(seed=0)
    for _ in range(500):
        obs2, *_ = env2.step(np.zeros(3, np.float32))
    np.testing.assert_allclose(obs2[:3] * 40 + 30, 30.0, atol=1e-4)


def test_same_seed_same_numbers_and_action_independent_noise():
    def run(policy, seed):
        env = CentralisedR2REnv(reference=ReferenceDistribution(step_probability=1.0))
        obs, _ = env.reset(seed=seed)
        out = []
        for k in range(200):
            obs, r, *_ = env.step(policy(k))
            out.append(obs)
        return np.array(out), env.line.noise.copy()

    zero = lambda k: np.zeros(3, np.float32)  # noqa: E731
    wiggle = lambda k: np.full(3, 0.3 * np.sin(0.1 * k), np.float32)  # noqa: E731
    a1, n1 = run(zero, 7)
    a2, n2 = run(zero, 7)
    _, n3 = run(wiggle, 7)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(n1, n3)  # the disturbance does not depend on the actions
    a4, _ = run(zero, 8)
    assert not np.array_equal(a1, a4)


def test_bad_actions_are_clear_errors():
    env = CentralisedR2REnv()
    env.reset(seed=0)
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan, 0, 0], np.float32))
    with pytest.raises(ActionError, match="outside the action space"):
        env.step(np.array([1.5, 0, 0], np.float32))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(4, np.float32))


def test_hard_limits_terminate_with_reason_and_finite_obs():
    env = CentralisedR2REnv(action_mode="absolute", noise_std=0.0, tension_hard_limits=(15.0, 200.0))
    env.reset(seed=0)
    for _ in range(500):
        obs, r, term, trunc, info = env.step(-np.ones(3, np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if term:
            break
    assert term and info["termination"] == "tension_limit"


def test_step_reference_and_velocity_reference_follow():
    ref = ReferenceSchedule(tension=(30.0, 20.0, 30.0), v0=0.01,
                            steps=(ReferenceStep(time=0.5, section=2, value=40.0),))
    env = CentralisedR2REnv(reference=ref, noise_std=0.0)
    obs, _ = env.reset(seed=0)
    refs = []
    for _ in range(60):
        refs.append(obs[6:9] * 40 + 30)
        obs, *_ = env.step(np.zeros(3, np.float32))
    refs = np.array(refs)
    np.testing.assert_allclose(refs[49], [30, 20, 30], atol=1e-5)
    np.testing.assert_allclose(refs[50], [30, 40, 30], atol=1e-5)


def test_reference_distribution_can_be_changed_between_episodes():
    env = CentralisedR2REnv(reference=ReferenceDistribution(tension_range=(27, 33)))
    env.reset(seed=0)
    env.set_reference(ReferenceDistribution(tension_range=(39, 40), step_probability=0.0))
    obs, _ = env.reset()
    assert np.all(obs[6:9] * 40 + 30 >= 39 - 1e-4)


def test_bad_reference_is_refused():
    from r2r_toolkit.task import ReferenceConfigError

    with pytest.raises(ReferenceConfigError, match="tension_range"):
        CentralisedR2REnv(reference=ReferenceDistribution(tension_range=(5.0, 30.0)))
    with pytest.raises(ReferenceConfigError, match="section"):
        CentralisedR2REnv(reference=ReferenceSchedule(steps=(ReferenceStep(time=0.1, section=4, value=30),)))
    with pytest.raises(TypeError, match="unknown option 'n_section'"):
        CentralisedR2REnv(n_section=3)


def test_parallel_local_ratio_mixes_rewards():
    env0 = r2r_toolkit.parallel_env(local_ratio=0.0)
    env1 = r2r_toolkit.parallel_env(local_ratio=1.0)
    env0.reset(seed=3)
    env1.reset(seed=3)
    acts = {a: np.array([0.2 * (i + 1)], np.float32) for i, a in enumerate(env0.possible_agents)}
    _, r0, _, _, info0 = env0.step(acts)
    _, r1, _, _, _ = env1.step(acts)
    line = info0["roller_1"]["line_reward"]
    assert all(v == pytest.approx(line) for v in r0.values())
    assert len({round(v, 12) for v in r1.values()}) > 1  # local rewards differ per roller
    assert env0.state().shape == (22,)


def test_centralised_matches_parallel_state():
    par = r2r_toolkit.parallel_env()
    cen = CentralisedR2REnv()
    par.reset(seed=5)
    cen.reset(seed=5)
    # the wrapper draws from its own generator, so seed both identically
    import gymnasium.utils.seeding as seeding

    par.reset_with_generator(seeding.np_random(5)[0])
    cen.par.reset_with_generator(seeding.np_random(5)[0])
    for k in range(20):
        a = np.array([0.1, -0.2, 0.3], np.float32) * np.sin(k)
        par.step({ag: a[i:i + 1] for i, ag in enumerate(par.possible_agents)})
        obs, *_ = cen.step(a)
    np.testing.assert_array_equal(par.state(), obs)


@pytest.mark.parametrize("bad,match", [
    (np.array([0.5, 9.0, np.nan]), "expected one"),   # three values for one agent: not its first
    ("0.1", "must be a number"),
    (np.array([]), "expected one"),
    ([[0.1, 0.2]], "expected one"),
    (True, "must be a number"),
    (None, "must be a number"),
    (np.nan, "NaN"),
    (1.5, "outside the action space"),
])
def test_parallel_env_refuses_what_the_gymnasium_env_refuses(bad, match):
    from r2r_toolkit.envs.parallel import R2RParallelEnv

    env = R2RParallelEnv()
    env.reset(seed=0)
    actions = {a: np.zeros(1, np.float32) for a in env.agents}
    actions["roller_2"] = bad
    with pytest.raises(ValueError, match=match):
        env.step(actions)


def test_parallel_env_refuses_unknown_and_missing_agents_and_non_dicts():
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.envs.parallel import R2RParallelEnv

    env = R2RParallelEnv()
    env.reset(seed=0)
    ok = {a: np.zeros(1, np.float32) for a in env.agents}
    with pytest.raises(ActionError, match="unknown agent 'roller_9'"):
        env.step({**ok, "roller_9": np.zeros(1)})
    with pytest.raises(ActionError, match="missing an action for 'roller_3'"):
        env.step({k: v for k, v in ok.items() if k != "roller_3"})
    with pytest.raises(ActionError, match="expected a dict"):
        env.step([0.0, 0.0, 0.0])
    env.step({**ok, "roller_1": 0.25, "roller_2": np.int64(0)})  # plain scalars are one number each
    cen = CentralisedR2REnv()
    cen.reset(seed=0)
    with pytest.raises(ActionError, match="must be numbers"):
        cen.step(np.array(["0.1", "0", "0"]))
    with pytest.raises(ActionError, match="shape"):
        cen.step(np.array([]))


def test_mismatch_line_keeps_the_design_feedforward_and_adds_the_disturbance():
    from r2r_toolkit.plant import PlantParams, feedforward_torque, steady_state_velocity
    from r2r_toolkit.task import LineTask, ReferenceSchedule, TaskSpec
    from r2r_toolkit.task.mismatch import CaseLineError, disturbance_torque, simulated_line

    design = PlantParams()
    true = simulated_line(design, {"f_b": [1.3, 1.0, 0.7], "E": 0.7})
    assert np.allclose(true.arrays().f_b, [13.0, 10.0, 7.0]) and true.EA == pytest.approx(0.7 * design.EA)
    spec = TaskSpec(noise_std=0.0, max_steps=50)
    dist = disturbance_torque([{"roller": 2, "torque": -0.5, "time": 0.1, "duration": 0.2}], 3, 50, design.dt)
    assert dist[:, 1].tolist() == [0.0] * 10 + [-0.5] * 20 + [0.0] * 20 and not dist[:, [0, 2]].any()
    line = LineTask(true, spec, ReferenceSchedule(), design_plant=design, disturbance=dist)
    line.reset(np.random.default_rng(0))
    T = np.full(3, 30.0)
    np.testing.assert_allclose(line.u_ff[0, 0], feedforward_torque(design, T, steady_state_velocity(design, T, 0.01)))
    np.testing.assert_allclose(line.v_ref[0, 0], steady_state_velocity(true, T, 0.01))  # the simulated line's own
    for _ in range(12):
        res = line.step(np.zeros((1, 3)))
    np.testing.assert_allclose(res.torque[0], line.u_ff[0, 11] + dist[11])  # the load torque reaches the roller
    with pytest.raises(CaseLineError, match="case.line.scale.E=\\[1.0, 2.0, 3.0\\]: one factor for the whole line"):
        simulated_line(design, {"E": [1, 2, 3]})
    with pytest.raises(CaseLineError, match="case.disturbance.0.roller=4"):
        disturbance_torque([{"roller": 4, "torque": 1.0}], 3, 50, design.dt)
