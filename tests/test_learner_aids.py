"""The learner's own aids (algo=residual_sac), the SAC instruments and the policy zoo."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from r2r_toolkit.controllers.obs_transform import (  # noqa: E402
    ObservationTransform,
    anchor_numpy,
    reference_anchor,
    symlog,
)
from r2r_toolkit.task import TaskSpec  # noqa: E402


def test_observation_transform_rescales_only_the_error_blocks():
    spec, n = TaskSpec(), 3
    tf = ObservationTransform.for_task(spec, n, tension_error=0.05, velocity_error=1e-4)
    obs = np.zeros((2, 7 * n + 1), np.float32)
    obs[0, 4 * n] = 0.003 / spec.T_range      # a 3 mN tension error in the task's units
    obs[0, 5 * n + 1] = 2e-4 / spec.v_range   # 0.2 mm/s velocity error
    obs[1, :] = 0.25                          # every other feature passes unchanged
    y = tf(obs)
    assert y[0, 4 * n] == pytest.approx(np.log1p(0.003 / 0.05), rel=1e-5)
    assert y[0, 5 * n + 1] == pytest.approx(np.log1p(2.0), rel=1e-5)
    keep = ~tf.mask
    np.testing.assert_array_equal(y[1, keep], obs[1, keep])
    # torch gives the same numbers
    np.testing.assert_allclose(tf(torch.from_numpy(obs)).numpy(), y, rtol=1e-6)
    # symlog is odd and linear near zero
    assert symlog(np.array([-1e-4]))[0] == pytest.approx(-1e-4, rel=1e-3)
    with pytest.raises(ValueError, match="tension_error"):
        ObservationTransform.for_task(spec, n, tension_error=0.0)
    assert ObservationTransform.from_arrays(tf.arrays()).mask.sum() == 2 * n


def test_reference_anchor_puts_the_state_on_its_reference():
    n = 3
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 7 * n + 1)).astype(np.float32)
    y = anchor_numpy(x, reference_anchor(n))
    np.testing.assert_array_equal(y[:, :n], x[:, 2 * n:3 * n])          # T := T_ref
    np.testing.assert_array_equal(y[:, n:2 * n], x[:, 3 * n:4 * n])     # v := v_ref
    np.testing.assert_array_equal(y[:, 4 * n:7 * n], 0.0)               # errors, previous action
    np.testing.assert_array_equal(y[:, 2 * n:4 * n], x[:, 2 * n:4 * n])  # references kept
    np.testing.assert_array_equal(y[:, -1], x[:, -1])                    # progress kept


def _update_both_engines(anchor, steps=4, E=2, B=64, n=3):
    from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper

    od = 7 * n + 1
    out = {}
    for engine in ("manual", "autograd"):
        hp = SACHyper(obs_dim=od, act_dim=n, net_arch=(64, 64), engine=engine, anchor=anchor, init_log_std=-2.0)
        sac = BatchedSAC(E, hp, [torch.Generator().manual_seed(i) for i in range(E)])
        g = torch.Generator().manual_seed(5)
        for _ in range(steps):
            obs, nxt = torch.randn(E, B, od, generator=g) * 0.3, torch.randn(E, B, od, generator=g) * 0.3
            act = torch.rand(E, B, n, generator=g) * 2 - 1
            sac.update(obs, act, torch.randn(E, B, generator=g), nxt, torch.zeros(E, B),
                       torch.randn(2, E, B, n, generator=g))
        out[engine] = (sac, obs)
    return out


def test_anchored_actor_is_zero_on_the_reference_and_engines_agree():
    torch.set_num_threads(1)
    n = 3
    out = _update_both_engines(reference_anchor(n))
    (m_sac, obs), (a_sac, _) = out["manual"], out["autograd"]
    for sac in (m_sac, a_sac):
        assert float(sac.act(sac.anchor_obs(obs[:, :8])).abs().max()) == 0.0
        assert float(sac.act(obs[:, :8]).abs().max()) > 0.0
    torch.testing.assert_close(m_sac.act(obs[:, :8]), a_sac.act(obs[:, :8]), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(m_sac.critic.flat, a_sac.critic.flat, rtol=1e-5, atol=1e-6)


def test_anchored_numpy_actor_equals_torch(tmp_path):
    from r2r_toolkit.controllers.numpy_actor import NumpyActor
    from r2r_toolkit.training.fast_sac.trainer import save_numpy_actor

    n = 3
    sac, obs = _update_both_engines(reference_anchor(n))["manual"]
    tf = ObservationTransform.for_task(TaskSpec(), n, 0.05, 1e-4)
    save_numpy_actor(tmp_path / "a.npz", sac, 1, tf)
    actor = NumpyActor.load(tmp_path / "a.npz")
    x = obs[1, :6].numpy()
    want = sac.act(torch.from_numpy(tf(x))[None].expand(2, -1, -1).contiguous())[1].numpy()
    np.testing.assert_allclose(actor(x), want, rtol=1e-5, atol=1e-6)
    assert np.abs(actor(anchor_numpy(x, reference_anchor(n)))).max() == 0.0


def test_discounted_returns_and_q_check():
    from r2r_toolkit.training.diagnostics import discounted_returns, q_against_return

    r = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    alive = np.array([[True, True], [True, True], [True, False]])
    G = discounted_returns(r, alive, 0.5)
    np.testing.assert_allclose(G[:, 0], [1 + 0.5 + 0.25, 1 + 0.5, 1])
    np.testing.assert_allclose(G[:, 1], [2 + 1, 2, 0])
    chk = q_against_return(G + 1.0, G, alive)
    assert chk["q_bias"] == pytest.approx(1.0)


def test_reward_contributions_add_up_to_the_reward():
    from r2r_toolkit.task.reward import line_reward, reward_contributions, reward_terms
    from r2r_toolkit.task.spec import RewardSpec

    spec = RewardSpec()
    rng = np.random.default_rng(3)
    T, v = 30 + rng.normal(0, 15, (5, 3)), 0.01 + rng.normal(0, 1e-3, (5, 3))
    terms = reward_terms(spec, T, v, np.full((5, 3), 30.0), np.full((5, 3), 0.01),
                         rng.uniform(-1, 1, (5, 3)), rng.uniform(-1, 1, (5, 3)))
    np.testing.assert_allclose(reward_contributions(spec, terms).sum(-1), line_reward(spec, terms), rtol=1e-12)


def test_learner_aids_are_checked_and_reward_transform_is_symlog():
    from r2r_toolkit.training.fast_sac.trainer import LearnerAids

    for bad in ({"warmup": "zero"}, {"reward_scale": 0.0}, {"reward_transform": "log"}, {"warmup_std": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            LearnerAids(**bad)
    tr = _residual_trainer([1], total=10)
    r = np.array([-400.0, -0.006, 0.01], np.float32)
    np.testing.assert_allclose(tr.learner_reward(r), np.sign(r) * np.log1p(np.abs(10 * r)), rtol=1e-6)


def _residual_trainer(seeds, total=700, out=None, **kw):
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.fast_sac.run import trainer_from_cfg

    cfg = compose("train", ["algo=residual_sac", f"algo.total_timesteps={total}", "algo.learning_starts=200",
                            "algo.batch_size=32", "algo.net_arch=[32,32]", "eval.freq=350", "eval.n_episodes=2",
                            "checkpoint.freq=350", "verbose=0", f"algo.seeds=[{','.join(map(str, seeds))}]",
                            *kw.pop("overrides", [])])
    return trainer_from_cfg(cfg, out)


def test_residual_sac_warms_up_near_zero_and_records_every_instrument(tmp_path):
    import pandas as pd

    from r2r_toolkit.training.diagnostics import DIAG_COLUMNS

    torch.set_num_threads(1)
    tr = _residual_trainer([4], out=tmp_path)
    assert tr.sac.hp.anchor is not None and tr.aids.warmup == "gaussian"
    acts = np.concatenate([tr._actions() for _ in range(200)])
    assert np.abs(acts).max() < 0.6 and 0.07 < acts.std() < 0.13  # N(0, 0.1^2), not uniform in [-1, 1]
    tr.train()
    d = pd.read_csv(tmp_path / "three_phase_s4" / "diagnostics.csv")
    assert list(d.columns) == list(DIAG_COLUMNS) and list(d["timesteps"]) == [350, 700]
    row = d.iloc[-1]
    for col in ("ent_coef", "entropy", "policy_std", "critic_loss", "critic_grad_norm", "actor_grad_norm",
                "q_mean", "mc_return", "ep_reward"):
        assert np.isfinite(row[col]), col
    assert row["episodes"] >= 1 and 0.0 <= row["hard_limit_fraction"] <= 1.0
    assert row["ent_coef"] != pytest.approx(0.01)  # the temperature moved from its start
    terms = [f"ep_{t}" for t in ("tension", "velocity", "effort", "smoothness", "violation", "success")]
    assert row[terms].sum() == pytest.approx(row["ep_reward"], rel=1e-9, abs=1e-12)
    assert (tmp_path / "three_phase_s4" / "tb").is_dir()


def test_residual_sac_same_seed_same_numbers_and_resume(tmp_path):
    torch.set_num_threads(1)
    a = _residual_trainer([2], out=tmp_path / "a")
    a.train()
    b = _residual_trainer([2])
    b.train()
    assert torch.equal(a.sac.actor.flat, b.sac.actor.flat) and torch.equal(a.sac.critic.flat, b.sac.critic.flat)
    import shutil

    shutil.rmtree(tmp_path / "a" / "checkpoints" / "step_700")
    (tmp_path / "a" / "checkpoints" / "latest.json").write_text('{"step": 350, "folder": "step_350"}')
    c = _residual_trainer([2], out=tmp_path / "a")
    assert c.resume() and c.t == 350
    c.train()
    assert torch.equal(a.sac.actor.flat, c.sac.actor.flat)
    assert json.dumps(c.diags, sort_keys=True) == json.dumps(a.diags, sort_keys=True)  # NaN-safe


def test_residual_sac_config_is_validated():
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    validate_fast_sac(compose("train", ["algo=residual_sac"]))
    for bad, field in ((["algo.warmup=zero"], "algo.warmup"), (["algo.reward_scale=-1"], "algo.reward_scale"),
                       (["algo.obs_transform.tension_error=0"], "algo.obs_transform.tension_error"),
                       (["algo.init_ent_coef=0"], "algo.init_ent_coef"), (["algo.actor_starts=-3"], "algo.actor_starts")):
        with pytest.raises(ConfigError, match=field):
            validate_fast_sac(compose("train", ["algo=residual_sac", *bad]))


def test_zoo_reference_errors_name_the_entry():
    from omegaconf import OmegaConf

    from r2r_toolkit import zoo
    from r2r_toolkit.controllers.factory import ControllerConfigError, _resolve_zoo

    with pytest.raises(zoo.ZooError, match="checkpoint=zoo:nope: unknown zoo policy"):
        zoo.resolve("zoo:nope")
    node = OmegaConf.create({"_target_": "r2r_toolkit.controllers.learned.SB3PolicyController", "_partial_": True,
                             "checkpoint": "zoo:nope", "device": "cpu"})
    with pytest.raises(ControllerConfigError, match="unknown zoo policy"):
        _resolve_zoo(node)


@pytest.mark.parametrize("name", __import__("r2r_toolkit.zoo", fromlist=["names"]).names())
def test_every_zoo_policy_scores_as_its_card_says(name):
    """Each shipped policy, scored on both cases through the harness (3 episodes), beats the
    feed-forward alone where its card says it does and not where it says it does not, and its card
    names what made it."""
    from r2r_toolkit import zoo
    from r2r_toolkit.training.zoo_entry import score_actor

    card = zoo.card(name)
    for key in ("command", "commit", "seed", "steps", "wall_time_s", "learner_config", "cpu", "scores",
                "beats_feedforward"):
        assert card.get(key) is not None, key
    got = score_actor(zoo.resolve(f"zoo:{name}"), baselines=("feedforward",), n_episodes=3)
    for case, key in (("nominal", "tension_mae"), ("step", "step_mae")):
        ours, ff = got[case]["policy"][key]["mean"], got[case]["feedforward"][key]["mean"]
        assert (ours < ff) == card["beats_feedforward"][case], (case, ours, ff)
        assert ours == pytest.approx(card["scores"][case][key]["mean"], rel=0.25)  # 3 of its 10 episodes


def test_the_zoo_ships_the_learned_three_phase_policy():
    """zoo:three_phase_s43 is residual_sac's seed-43 three-phase policy and beats feed-forward on both cases."""
    from r2r_toolkit import zoo

    assert {"three_phase_s43", "paper_three_phase_s43"} <= set(zoo.names())
    card = zoo.card("three_phase_s43")
    assert card["learner"] == "residual_sac" and card["seed"] == 43 and card["curriculum"] == "three_phase"
    assert card["beats_feedforward"] == {"nominal": True, "step": True}
    assert zoo.card("paper_three_phase_s43")["learner"] == "fast_sac"


def test_critic_arch_and_gradient_steps(tmp_path):
    """``algo.critic_arch`` sizes the critics alone; ``algo.gradient_steps`` runs that many updates per env step."""
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    torch.set_num_threads(1)
    wide = _residual_trainer([2], total=260, overrides=["algo.critic_arch=[48,40]", "algo.gradient_steps=3"])
    assert wide.sac.critic.sizes == (22 + 3, 48, 40, 1) and wide.sac.actor.sizes == (22, 32, 32, 6)
    one = _residual_trainer([2], total=260, overrides=["algo.critic_arch=[48,40]"])
    calls = []
    for tr in (wide, one):
        update, count = tr._update, []
        tr._update = lambda update=update, count=count: (count.append(1), update())
        while tr.t < 260:
            tr.step()
        calls.append(len(count))
    assert calls == [180, 60]  # 60 env steps after the 200 warm-up steps, three updates each with gradient_steps=3
    assert not torch.equal(wide.sac.actor.flat, one.sac.actor.flat)
    for bad, field in ((["algo.critic_arch=[0]"], "algo.critic_arch"), (["algo.gradient_steps=0"], "algo.gradient_steps")):
        with pytest.raises(ConfigError, match=field):
            validate_fast_sac(compose("train", ["algo=residual_sac", *bad]))


def test_critic_direction_returns_score_the_selection_episodes():
    """eps = 0 is the deployed policy on the run's own selection episodes (the returns evaluate() gives);
    a step along the critic's action gradient changes them, the same numbers each time."""
    from r2r_toolkit.training.fast_sac.direction import direction_returns

    torch.set_num_threads(1)
    tr = _residual_trainer([5], total=400, overrides=["algo.selection_episodes=3"])
    while tr.t < 400:
        tr.step()
    tr._set_phases()
    mean, _ = tr.evaluate()
    task0, learner0, stepped = direction_returns(tr, 0.0)
    assert task0.shape == (3,) and task0.mean() == pytest.approx(mean[0], rel=1e-9)
    assert np.all(np.isfinite(learner0)) and not np.allclose(learner0, task0)  # symlog(10 r) / 10, not r
    assert stepped.dtype == bool and stepped.shape == (3,)
    up, _, stepped_up = direction_returns(tr, 0.05)
    again, _, _ = direction_returns(tr, 0.05)
    np.testing.assert_array_equal(stepped_up, stepped)  # the episodes' reference draws, whatever the policy
    np.testing.assert_array_equal(up, again)
    assert not np.allclose(up, task0)


def test_observation_keep_shows_the_networks_only_the_named_blocks():
    """``obs_transform.keep``: the blocks not named reach the networks as 0; the saved transform
    carries it; an unknown block name is refused in one line naming it."""
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.controllers.obs_transform import OBS_BLOCKS
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    spec, n = TaskSpec(), 3
    keep = ["tension_error", "velocity_error", "prev_action"]
    tf = ObservationTransform.for_task(spec, n, 0.05, 1e-4, keep=keep)
    full = ObservationTransform.for_task(spec, n, 0.05, 1e-4)
    x = np.random.default_rng(0).normal(size=(5, 7 * n + 1)).astype(np.float32)
    y, z = tf(x), full(x)
    np.testing.assert_array_equal(y[:, :4 * n], 0.0)
    np.testing.assert_array_equal(y[:, -1], 0.0)
    np.testing.assert_array_equal(y[:, 4 * n:7 * n], z[:, 4 * n:7 * n])
    np.testing.assert_array_equal(ObservationTransform.from_arrays(tf.arrays())(x), y)
    assert OBS_BLOCKS[-1] == "progress" and len(OBS_BLOCKS) == 8
    with pytest.raises(ValueError, match="keep"):
        ObservationTransform.for_task(spec, n, keep=["tension_err"])
    tr = _residual_trainer([2], total=260, overrides=[f"algo.obs_transform.keep=[{','.join(keep)}]"])
    np.testing.assert_array_equal(tr._view(x), y)
    with pytest.raises(ConfigError, match="algo.obs_transform.keep"):
        validate_fast_sac(compose("train", ["algo=residual_sac", "algo.obs_transform.keep=[speed]"]))
