"""The batched torch line and its rsl-rl VecEnv: same MDP as the numpy core, VecEnv contract."""

import numpy as np
import pytest
import torch
from gymnasium.utils import seeding

from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.envs.parallel import R2RParallelEnv
from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv
from r2r_toolkit.envs.torch_line import TorchLineTask
from r2r_toolkit.task import (
    ReferenceDistribution,
    ReferenceSchedule,
    ReferenceStep,
    RewardSpec,
    TaskSpec,
    centralised_observation,
    local_observation,
    reward_terms,
)


def _step_reference(n):
    return ReferenceSchedule(tension=[30.0] * n, v0=0.01,
                             steps=(ReferenceStep(time=0.5, value=38.0, section=2),))


def _actions(n, steps, seed):
    rng = np.random.default_rng(seed)
    # wide actions (some saturate) so the reward's effort, smoothness and EMA all matter
    return np.clip(rng.normal(0.0, 0.6, size=(steps, n)), -1.0, 1.0)


@pytest.mark.parametrize("n", [3, 6])
@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-9), (torch.float32, 1e-5)])
def test_trajectory_equals_gymnasium_env(n, dtype, tol):
    """Same generator, same actions: the torch batch replays the Gymnasium env's trajectory."""
    ref = _step_reference(n)
    env = CentralisedR2REnv(n_sections=n, reference=ref, max_steps=120)
    seed = 7
    obs_np, _ = env.reset(seed=seed)
    line = env.line
    task = TorchLineTask(line.params, line.spec, ref, num_envs=1, dtype=dtype)
    obs_t = task.reset(seeding.np_random(seed)[0])
    np.testing.assert_allclose(obs_t[0].numpy(), obs_np, atol=1e-6)
    assert torch.equal(task.noise[0].cpu(), torch.as_tensor(line.noise[0], dtype=dtype))
    rel = lambda a, b: np.max(np.abs(a - b) / (np.abs(b) + 1e-3))  # noqa: E731
    acts = _actions(n, 120, seed=1)
    for k, a in enumerate(acts):
        obs_np, r_np, term, trunc, info = env.step(a)
        res = task.step(torch.as_tensor(a[None], dtype=dtype))
        assert rel(task.T[0].double().numpy(), line.T[0]) < tol, k
        assert rel(task.v[0].double().numpy(), line.v[0]) < tol, k
        np.testing.assert_allclose(res.obs[0].numpy(), obs_np, atol=1e-6)
        assert abs(float(res.reward[0]) - r_np) <= 10 * tol * (abs(r_np) + 1e-2), k
        np.testing.assert_allclose(res.torque[0].double().numpy(), info["torque"], rtol=tol, atol=1e-9)
        assert bool(res.terminated[0]) == term and bool(res.truncated[0]) == trunc
    assert trunc and task.T_ref[0, -1, 1] == 38.0  # the reference step happened


def test_task_functions_give_equal_answers_on_arrays_and_tensors():
    # one implementation (r2r_toolkit.task over task.xp) for both cores: the same numbers either way
    from r2r_toolkit.task.line_task import termination

    rng = np.random.default_rng(0)
    B, n = 5, 4
    spec = TaskSpec(reward=RewardSpec(violation="count"))
    T, Tr = rng.uniform(5, 60, (B, n)), rng.uniform(20, 40, (B, n))
    v, vr = rng.uniform(0.005, 0.015, (B, n)), rng.uniform(0.009, 0.011, (B, n))
    a, a0 = rng.uniform(-1, 1, (B, n)), rng.uniform(-1, 1, (B, n))
    T[0, 0] = np.nan
    ph = rng.uniform(0, 1, B)
    o_np = centralised_observation(spec, T, v, Tr, vr, a, ph)
    t = lambda x: torch.as_tensor(x)  # noqa: E731
    o_t = centralised_observation(spec, t(T), t(v), t(Tr), t(vr), t(a), t(ph))
    assert isinstance(o_t, torch.Tensor) and o_t.dtype == torch.float32 and o_np.dtype == np.float32
    np.testing.assert_array_equal(o_t.numpy(), o_np)
    np.testing.assert_array_equal(local_observation(o_t, n).numpy(), local_observation(o_np, n))
    T3 = np.nan_to_num(T, nan=30.0)
    T3[1, 2], v3 = 250.0, v.copy()
    v3[3, 0] = 0.9
    codes_np = termination(spec, T, v3)
    assert codes_np.tolist() == [1, 0, 0, 3, 0]
    np.testing.assert_array_equal(termination(spec, t(T), t(v3)).numpy(), codes_np)
    assert termination(spec, t(T3), t(v)).tolist() == termination(spec, T3, v).tolist() == [0, 2, 0, 0, 0]
    for viol in ("hinge", "count"):
        rs = RewardSpec(violation=viol)
        T2 = np.nan_to_num(T, nan=30.0)
        tn, tt = reward_terms(rs, T2, v, Tr, vr, a, a0), reward_terms(rs, t(T2), t(v), t(Tr), t(vr), t(a), t(a0))
        assert isinstance(tt.violation, torch.Tensor) and tt.violation.dtype == torch.float64
        for f in ("sq_tension_error", "sq_velocity_error", "effort", "smoothness", "violation", "success"):
            np.testing.assert_allclose(getattr(tt, f).numpy(), getattr(tn, f), rtol=1e-12)


def test_hard_limit_termination_and_reset():
    env = R2RVecEnv(num_envs=4, seed=0, max_steps=50)
    env.task.T[2, 1] = 250.0  # beyond the 200 N hard limit
    obs, rew, dones, extras = env.step(torch.zeros(4, 3))
    assert dones.tolist() == [0, 0, 1, 0]
    assert not extras["time_outs"].any()
    assert env.episode_length_buf.tolist() == [1, 1, 0, 1]  # only env 2 restarted
    assert extras["log"]["/episode/terminated"] == 1.0
    assert float(obs["policy"][2, -1]) == 0.0 and float(obs["policy"][0, -1]) == pytest.approx(1 / 50)


@pytest.mark.parametrize("view", ["centralised", "per_roller"])
def test_vecenv_contract(view):
    from rsl_rl.env import VecEnv

    B, n, K = 3, 3, 20
    env = R2RVecEnv(num_envs=B, view=view, seed=1, max_steps=K, local_ratio=0.5,
                    reference=ReferenceDistribution())
    assert isinstance(env, VecEnv)
    agents = B * n if view == "per_roller" else B
    assert env.num_envs == agents and env.num_actions == (1 if view == "per_roller" else n)
    assert env.max_episode_length == K and str(env.device) == "cpu" and isinstance(env.cfg, dict)
    obs = env.get_observations()
    assert obs.batch_size == torch.Size([agents])
    d_pol = 12 if view == "per_roller" else 7 * n + 1
    assert obs["policy"].shape == (agents, d_pol) and obs["policy"].dtype == torch.float32
    assert obs["critic"].shape[0] == agents
    # stagger the episodes: envs end at different steps and reset alone
    env.episode_length_buf = torch.arange(agents) // (n if view == "per_roller" else 1) * 5
    for _ in range(K):
        obs, rew, dones, extras = env.step(torch.full((agents, env.num_actions), 2.0))  # clipped
        assert rew.shape == (agents,) and dones.shape == (agents,) and rew.dtype == torch.float32
        assert extras["time_outs"].shape == (agents,) and isinstance(extras["log"], dict)
        assert torch.equal(extras["time_outs"].long(), dones)  # nothing terminates here
        assert env.episode_length_buf.shape == (agents,)
        assert torch.all(env.episode_length_buf[dones.bool()] == 0)
        if dones.any():
            assert not dones.all()  # per-env resets, not a batch reset
    assert env.common_step_counter == K


def test_per_roller_matches_pettingzoo():
    """Per-roller view: local observations and mixed rewards equal the PettingZoo env's."""
    n, lr, seed = 3, 0.3, 5
    par = R2RParallelEnv(local_ratio=lr, n_sections=n)
    obs_pz, _ = par.reset(seed=seed)
    env = R2RVecEnv(num_envs=1, view="per_roller", local_ratio=lr, dtype=torch.float64, seed=0)
    env.rng = seeding.np_random(seed)[0]
    env._obs = env.task.reset(env.rng)
    o = env.get_observations()["policy"].numpy()
    np.testing.assert_allclose(o, np.stack([obs_pz[a] for a in par.possible_agents]), atol=1e-6)
    for a in _actions(n, 30, seed=2):
        obs_pz, rew_pz, *_ = par.step({ag: a[i:i + 1] for i, ag in enumerate(par.possible_agents)})
        o, r, _, _ = env.step(torch.as_tensor(a[:, None]))
        np.testing.assert_allclose(r.numpy(), [rew_pz[ag] for ag in par.possible_agents], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(o["policy"].numpy(), np.stack([obs_pz[ag] for ag in par.possible_agents]),
                                   atol=1e-6)


def test_curriculum_switches_phases():
    phases = [(0.5, ReferenceDistribution(tension_range=(29.0, 31.0))),
              (1.0, ReferenceDistribution(tension_range=(20.0, 21.0)))]
    env = R2RVecEnv(num_envs=8, seed=0, max_steps=10, curriculum=phases, total_steps=20)
    for _ in range(9):
        env.step(torch.zeros(8, 3))
    assert env.phase == 0 and float(env.task.T_ref[:, 0].min()) >= 29.0
    for _ in range(11):
        _, _, _, extras = env.step(torch.zeros(8, 3))
    assert env.phase == 1 and extras["log"]["/curriculum/phase"] == 1.0
    assert float(env.task.T_ref[:, 0].max()) <= 21.0  # episodes begun in phase 2


def test_bad_options_fail_clearly():
    with pytest.raises(ValueError, match="view="):
        R2RVecEnv(view="ring")
    with pytest.raises(ValueError, match="action shape"):
        TorchLineTask(CentralisedR2REnv().line.params, TaskSpec(), ReferenceSchedule(), 2).step(torch.zeros(3, 3))
