"""n-step critic targets (``algo.n_step``): the window's arithmetic, the trainer's buffer and resume."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from r2r_toolkit.training.fast_sac.nstep import NStepWindow  # noqa: E402


def _episodes(rng, E, T, od=4, ad=2):
    """T random steps of E runs with terminations and time-outs sprinkled in."""
    obs = rng.normal(size=(T, E, od)).astype(np.float32)
    act = rng.normal(size=(T, E, ad)).astype(np.float32)
    rew = rng.normal(size=(T, E)).astype(np.float32)
    nxt = rng.normal(size=(T, E, od)).astype(np.float32)
    fin = rng.random((T, E)) < 0.2
    done = (fin & (rng.random((T, E)) < 0.5)).astype(np.float32)  # half the ends are terminations
    return obs, act, rew, nxt, done, fin


def _direct(rew, nxt, done, fin, s, e, n, gamma):
    """The n-step target's pieces for the transition starting at step s of run e, by definition."""
    R, k = 0.0, 0
    while True:
        R += gamma ** k * float(rew[s + k, e])
        if fin[s + k, e] or k == n - 1:
            break
        k += 1
    K = k + 1
    # y = R + gamma^K (1 - d) V(next): the window stores done' with gamma (1 - done') = gamma^K (1 - d)
    return R, nxt[s + K - 1, e], gamma ** K * (1.0 - float(done[s + K - 1, e]))


@pytest.mark.parametrize("n", [2, 3, 5])
def test_window_gives_the_n_step_target_cut_at_episode_ends(n):
    rng = np.random.default_rng(n)
    E, T, gamma = 3, 60, 0.99
    obs, act, rew, nxt, done, fin = _episodes(rng, E, T)
    w = NStepWindow(E, n, gamma, 4, 2)
    out = [w.push(obs[t], act[t], rew[t], nxt[t], done[t], fin[t]) for t in range(T)]
    assert all(o is None for o in out[:n - 1])
    for t in range(n - 1, T):
        o, a, r, x, d = out[t]
        s = t - n + 1
        np.testing.assert_array_equal(o, obs[s])
        np.testing.assert_array_equal(a, act[s])
        for e in range(E):
            R, x_e, boot = _direct(rew, nxt, done, fin, s, e, n, gamma)
            assert r[e] == pytest.approx(R, rel=1e-5, abs=1e-6)
            np.testing.assert_array_equal(x[e], x_e)
            assert gamma * (1.0 - d[e]) == pytest.approx(boot, rel=1e-5, abs=1e-7)


def test_window_of_one_is_the_transition_itself():
    rng = np.random.default_rng(0)
    obs, act, rew, nxt, done, fin = _episodes(rng, 2, 20)
    w = NStepWindow(2, 1, 0.99, 4, 2)
    for t in range(20):
        for got, want in zip(w.push(obs[t], act[t], rew[t], nxt[t], done[t], fin[t]),
                             (obs[t], act[t], rew[t], nxt[t], done[t]), strict=True):
            np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="n_step=0"):
        NStepWindow(2, 0, 0.99, 4, 2)


def _trainer(overrides, total=500, out=None):
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.fast_sac.run import trainer_from_cfg

    cfg = compose("train", ["algo=residual_sac", f"algo.total_timesteps={total}", "algo.learning_starts=200",
                            "algo.batch_size=32", "algo.net_arch=[32,32]", "eval.freq=250", "eval.n_episodes=2",
                            "checkpoint.freq=250", "verbose=0", "algo.seeds=[3]", *overrides])
    return trainer_from_cfg(cfg, out)


def test_trainer_stores_n_step_returns_and_resumes_to_the_same_numbers(tmp_path):
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    torch.set_num_threads(1)
    one, three = _trainer([]), _trainer(["algo.n_step=3"])
    g = three.sac.hp.gamma
    for tr in (one, three):  # the warm-up's actions do not depend on the buffer: the same trajectory
        while tr.t < 150:
            tr.step()
    assert (one.buffer.size, three.buffer.size) == (150, 148)
    r1, r3 = one.buffer.reward[0, :150], three.buffer.reward[0, :148]
    assert one.spec.max_steps > 150 and not one.buffer.done[0, :150].any()  # no episode ends: every window full
    torch.testing.assert_close(r3, r1[:148] + g * r1[1:149] + g * g * r1[2:150])
    torch.testing.assert_close(three.buffer.next_obs[0, :148], one.buffer.next_obs[0, 2:150])
    torch.testing.assert_close(three.buffer.done[0, :148], torch.full((148,), 1.0 - g * g))
    # the window travels with the checkpoint: a resumed run ends with the same weights
    import shutil

    a = _trainer(["algo.n_step=3"], out=tmp_path / "a")
    a.train()
    shutil.rmtree(tmp_path / "a" / "checkpoints" / "step_500")
    (tmp_path / "a" / "checkpoints" / "latest.json").write_text('{"step": 250, "folder": "step_250"}')
    c = _trainer(["algo.n_step=3"], out=tmp_path / "a")
    assert c.resume() and c.t == 250
    c.train()
    assert torch.equal(a.sac.actor.flat, c.sac.actor.flat) and torch.equal(a.sac.critic.flat, c.sac.critic.flat)
    assert not torch.equal(a.sac.critic.flat, _trained(_trainer([])).sac.critic.flat)
    with pytest.raises(ConfigError, match="algo.n_step"):
        validate_fast_sac(compose("train", ["algo=residual_sac", "algo.n_step=0"]))


def _trained(tr):
    tr.train()
    return tr


def test_training_steps_replays_the_references_the_run_trains_on(tmp_path):
    """The replay of a run's training references (tools/training_references.py) gives the steps
    that training meets, episode by episode, and a run's diagnostics confirm full-length episodes."""
    from r2r_toolkit.training.fast_sac.exposure import full_length_episodes, training_steps

    over = ["algo.learning_starts=2000", "curriculum=three_phase", "algo.seeds=[15]"]
    rows = training_steps(_trainer(over, total=2000))
    tr = _trainer(over, total=2000)
    K, seen = tr.spec.max_steps, []
    for t in range(2000):
        if t % K == 0:
            T = tr.lines[0].T_ref[0]
            seen.append(float(np.abs(T[-1] - T[0]).max()))
        tr.step()
    np.testing.assert_array_equal(rows[:, 0], np.arange(4) * K)
    np.testing.assert_allclose(rows[:, 2], seen)
    assert (rows[:, 2] > 0).sum() == 1 and list(rows[:, 1]) == [0, 0, 1, 1]  # one step; the phases as trained
    with pytest.raises(ValueError, match="not a fresh one"):
        training_steps(tr)
    (tmp_path / "diagnostics.csv").write_text("timesteps,episodes\n1000,2\n2000,2\n")
    assert full_length_episodes(tmp_path, 500) is True
    (tmp_path / "diagnostics.csv").write_text("timesteps,episodes\n1000,3\n2000,2\n")
    assert full_length_episodes(tmp_path, 500) is False
