"""algo.base=lqr: the fast / residual SAC's action as a residual on the tuned LQR (a labelled variant)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from r2r_toolkit.controllers.lqr import LQRController  # noqa: E402
from r2r_toolkit.controllers.residual_base import LQRBase, make_base, tuned_lqr_settings  # noqa: E402
from r2r_toolkit.plant import PlantParams  # noqa: E402
from r2r_toolkit.task import TaskSpec  # noqa: E402


def _observations(n=3, rows=16, seed=0):
    from r2r_toolkit.config import compose
    from r2r_toolkit.task import LineTask
    from r2r_toolkit.training.curriculum import curriculum_from_cfg

    spec = TaskSpec()
    cur = curriculum_from_cfg(compose("train", []).curriculum, spec.reward.tension_bounds)
    line = LineTask(PlantParams(), spec, cur.phases[-1].reference, n_envs=rows)
    rng = np.random.default_rng(seed)
    obs = line.reset(rng)
    for _ in range(30):  # off the reference: random torques move the line
        obs = line.step(rng.uniform(-0.5, 0.5, size=(rows, n))).obs
    return obs


def test_lqr_base_is_the_tuned_lqr_and_combines_with_clipping():
    plant, spec = PlantParams(), TaskSpec()
    base = make_base("lqr", plant, spec)
    lqr = LQRController(plant, spec, **tuned_lqr_settings())
    obs = _observations()
    got = base(obs)
    np.testing.assert_allclose(got, np.stack([lqr.act(o) for o in obs]), rtol=1e-12, atol=1e-15)
    assert np.abs(got).max() > 1e-3  # the observations are off the reference: a real feedback
    res = np.full_like(got, 0.9)
    np.testing.assert_array_equal(base.combine(obs, res), np.clip(got + 0.9, -1.0, 1.0))
    assert make_base("feedforward", plant, spec) is None
    with pytest.raises(ValueError, match="algo.base='pid'"):
        make_base("pid", plant, spec)
    with pytest.raises(ValueError, match="integral=true"):
        LQRBase(plant, spec, {**tuned_lqr_settings(), "integral": True})


def _trainer(out=None, extra=()):
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.fast_sac.run import trainer_from_cfg

    cfg = compose("train", ["algo=residual_sac_lqr", "algo.total_timesteps=400", "algo.learning_starts=200",
                            "algo.batch_size=32", "algo.net_arch=[32,32]", "eval.freq=200", "algo.selection_episodes=2",
                            "checkpoint.freq=0", "verbose=0", "seed=3", *extra])
    return trainer_from_cfg(cfg, out)


def test_a_zero_residual_scores_exactly_as_the_lqr(tmp_path):
    """With the actor's output layer at zero (actor_out_gain=0) the residual is exactly zero: the
    selection return equals the LQR's on the same episodes, in training and through the saved actor."""
    from r2r_toolkit.controllers.learned import NumpyPolicyController

    torch.set_num_threads(1)
    tr = _trainer(tmp_path, ["algo.actor_out_gain=0.0"])
    assert tr.base is not None and tr.base.name == "lqr"
    tr.train()
    first = tr.curves[0][0]  # step 200: the end of the warm-up, before any update
    assert first["eval_mean_reward"] == pytest.approx(first["lqr_eval_reward"], rel=1e-12)
    run = tmp_path / "three_phase_s3"
    ctrl = NumpyPolicyController(PlantParams(), TaskSpec(), run, model="best")
    lqr = LQRController(PlantParams(), TaskSpec(), **tuned_lqr_settings())
    assert ctrl.base is not None
    for o in _observations(rows=8, seed=1):
        np.testing.assert_allclose(ctrl.act(o), lqr.act(o), atol=1e-7)


def test_the_line_receives_the_lqr_plus_the_residual():
    torch.set_num_threads(1)
    tr = _trainer()
    obs = _observations(rows=4)
    act = np.random.default_rng(2).uniform(-0.3, 0.3, size=(4, 3))
    np.testing.assert_array_equal(tr._line_action(obs, act), np.clip(tr.base(obs) + act, -1.0, 1.0))
    ff = _trainer(extra=["algo.base=feedforward"])
    assert ff.base is None
    np.testing.assert_array_equal(ff._line_action(obs, act), act)


def test_a_saved_actor_without_a_base_is_a_residual_on_the_feed_forward(tmp_path):
    from r2r_toolkit.controllers.learned import NumpyPolicyController

    torch.set_num_threads(1)
    tr = _trainer(tmp_path, ["algo.base=feedforward", "algo.total_timesteps=200"])
    tr.train()
    ctrl = NumpyPolicyController(PlantParams(), TaskSpec(), tmp_path / "three_phase_s3", model="last")
    assert ctrl.base is None and "base" not in ctrl.actor.base_arrays


def test_algo_base_is_validated():
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    validate_fast_sac(compose("train", ["algo=residual_sac_lqr"]))
    with pytest.raises(ConfigError, match=r"algo.base=pid: must be feedforward or lqr"):
        validate_fast_sac(compose("train", ["algo=residual_sac", "algo.base=pid"]))


def test_residual_scale_bounds_the_residual_and_travels_with_the_actor(tmp_path):
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.controllers.learned import NumpyPolicyController
    from r2r_toolkit.training.fast_sac.run import validate_fast_sac

    torch.set_num_threads(1)
    tr = _trainer(tmp_path, ["algo.residual_scale=0.2", "algo.total_timesteps=200"])
    obs = _observations(rows=4)
    act = np.ones((4, 3))
    np.testing.assert_array_equal(tr._line_action(obs, act), np.clip(tr.base(obs) + 0.2, -1.0, 1.0))
    tr.train()
    ctrl = NumpyPolicyController(PlantParams(), TaskSpec(), tmp_path / "three_phase_s3", model="last")
    assert ctrl.base.residual_scale == 0.2
    for bad in (["algo=residual_sac_lqr", "algo.residual_scale=0"], ["algo=residual_sac_lqr", "algo.residual_scale=1.5"],
                ["algo=residual_sac", "algo.residual_scale=0.5"]):
        with pytest.raises(ConfigError, match="algo.residual_scale="):
            validate_fast_sac(compose("train", bad))
