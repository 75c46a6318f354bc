"""Model selection a researcher can trust: the same selection episodes at every evaluation, the
baselines scored on them, a Polyak-averaged deployed actor, and the curve criterion."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")


def _trainer(seed=3, total=600, out=None, n_eval=3, **kw):
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    # steps in a third of the episodes: draws differ a lot from one episode to the next
    cur = Curriculum("one_phase", (Phase(1.0, ReferenceDistribution((25.0, 35.0), (0.009, 0.011), 0.3)),))
    sched = Schedule(total_timesteps=total, learning_starts=200, batch_size=32, eval_freq=300,
                     n_eval_episodes=n_eval, checkpoint_freq=300, baselines=kw.pop("baselines", True))
    return FastSACTrainer([RunSpec(seed, cur)], PlantParams(), TaskSpec(), schedule=sched, out_dir=out,
                          verbose=0, net_arch=(32, 32), **kw)


def test_every_evaluation_draws_the_same_episodes():
    """Without an update in between, two evaluations give the same returns (the episodes are the
    same), and these differ from what a generator that advances would have drawn."""
    torch.set_num_threads(1)
    tr = _trainer()
    first, _ = tr.evaluate()
    for _ in range(50):
        tr.step()  # warm-up only: the actor does not change
    second, _ = tr.evaluate()
    np.testing.assert_array_equal(first, second)
    rng = tr.selection_rng(0)
    tr.eval_lines[0].reset(rng)
    advanced = tr.eval_lines[0].reset(rng)  # the episodes an advancing generator draws next
    again = tr.eval_lines[0].reset(tr.selection_rng(0))
    assert not np.allclose(advanced, again)


def test_selection_stream_is_not_a_test_case_stream():
    """The selection episodes are not the test cases' (conf/case seeds through episode_seed)."""
    from r2r_toolkit.evaluation.rollout import episode_seed

    tr = _trainer(seed=7)
    case_first_draws = {np.random.default_rng(episode_seed(2024, e)).random() for e in range(10)}
    assert tr.selection_rng(0).random() not in case_first_draws


def test_baselines_scored_on_the_selection_episodes(tmp_path):
    """The curve carries the LQR's and the feed-forward's returns on the same episodes; the tuned
    LQR earns more than the zero residual on them, and recomputing gives the same numbers."""
    from r2r_toolkit.training.baselines import selection_returns

    torch.set_num_threads(1)
    tr = _trainer(out=tmp_path)
    tr.train()
    rows = tr.curves[0]
    assert all(r["lqr_eval_reward"] > r["feedforward_eval_reward"] for r in rows)
    again = selection_returns(tr.plant, tr.spec, tr.eval_lines[0].reference, 3, tr.selection_rng(0))
    assert again == {"lqr": rows[-1]["lqr_eval_reward"], "feedforward": rows[-1]["feedforward_eval_reward"]}
    import pandas as pd

    curve = pd.read_csv(tmp_path / "one_phase_s3" / "curve.csv")
    assert {"lqr_eval_reward", "feedforward_eval_reward"} <= set(curve.columns)
    np.testing.assert_allclose(curve["lqr_eval_reward"], [r["lqr_eval_reward"] for r in rows])


def test_feedforward_baseline_equals_a_zero_policy():
    """The feed-forward's selection return equals the trainer's own evaluation of a zero residual."""
    from r2r_toolkit.training.baselines import selection_returns

    torch.set_num_threads(1)
    tr = _trainer(baselines=False)
    with torch.no_grad():
        for w, b in zip(tr.sac.actor.weights, tr.sac.actor.biases, strict=True):
            w.zero_()
            b.zero_()
    tr.sac.refresh_weights()
    mean, _ = tr.evaluate()
    ff = selection_returns(tr.plant, tr.spec, tr.eval_lines[0].reference, 3, tr.selection_rng(0), ("feedforward",))
    assert mean[0] == pytest.approx(ff["feedforward"], rel=1e-9)


def test_averaged_actor_is_deployed_and_resumes(tmp_path):
    """With actor_polyak the saved actors are the average, not the live actor; inside
    deployed_actor() the actor is the average and is restored after; a resumed run ends with
    the same live and averaged weights."""
    from r2r_toolkit.controllers.numpy_actor import NumpyActor

    torch.set_num_threads(1)
    a = _trainer(out=tmp_path / "a", actor_polyak=0.05, baselines=False)
    a.train()
    obs = torch.from_numpy(np.random.default_rng(1).normal(size=(1, 4, a.obs_dim)).astype(np.float32))
    live = a.sac.act(obs)
    with a.sac.deployed_actor():
        avg = a.sac.act(obs)
    assert torch.equal(a.sac.act(obs), live) and not torch.allclose(avg, live)
    saved = NumpyActor.load(tmp_path / "a" / "one_phase_s3" / "last_actor.npz")(obs[0].numpy())
    np.testing.assert_allclose(saved, avg[0].numpy(), rtol=1e-5, atol=1e-6)
    import shutil

    shutil.rmtree(tmp_path / "a" / "checkpoints" / "step_600")
    (tmp_path / "a" / "checkpoints" / "latest.json").write_text('{"step": 300, "folder": "step_300"}')
    c = _trainer(out=tmp_path / "a", actor_polyak=0.05, baselines=False)
    assert c.resume() and c.t == 300
    c.train()
    assert torch.equal(c.sac.act(obs), live)
    with c.sac.deployed_actor():
        assert torch.equal(c.sac.act(obs), avg)


def test_averaged_actor_with_weight_one_is_the_live_actor():
    torch.set_num_threads(1)
    a = _trainer(actor_polyak=1.0, baselines=False, total=400)
    a.train()
    obs = torch.zeros(1, 2, a.obs_dim)
    with a.sac.deployed_actor():
        avg = a.sac.act(obs)
    assert torch.equal(avg, a.sac.act(obs))


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5])
def test_actor_polyak_out_of_range_is_refused(value):
    from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper

    with pytest.raises(ValueError, match="actor_polyak"):
        BatchedSAC(1, SACHyper(obs_dim=22, act_dim=3, actor_polyak=value))


def test_curve_holds():
    from r2r_toolkit.training.baselines import curve_holds

    def rows(rewards, lqr=5.0, ff=0.0):
        return [{"timesteps": 1000 * (i + 1), "eval_mean_reward": r, "lqr_eval_reward": lqr,
                 "feedforward_eval_reward": ff} for i, r in enumerate(rewards)]

    assert curve_holds(rows([-9, 1, 5.5, 3, 4]))["holds"] is True
    out = curve_holds(rows([-9, 5.5, -1, 6]))
    assert out["holds"] is False and out["reached_at"] == 2000 and out["worst_after"] == -1
    assert curve_holds(rows([-9, -1, 1]))["holds"] is None  # never reached the LQR
    assert curve_holds([{"timesteps": 1, "eval_mean_reward": 1.0, "lqr_eval_reward": "",
                         "feedforward_eval_reward": ""}])["holds"] is None  # no baselines scored


def test_sqrt_transform_is_odd_linear_near_zero_and_grows_as_a_square_root():
    from r2r_toolkit.training.fast_sac.trainer import sqrt_transform

    x = np.array([-1e6, -3.0, -1e-6, 0.0, 1e-6, 3.0, 1e6])
    h = sqrt_transform(x)
    np.testing.assert_allclose(h, -h[::-1])
    assert h[3] == 0.0 and h[4] == pytest.approx(0.5e-6 * (1 + 2e-3), rel=1e-6)  # slope 1/2 + eps at 0
    assert h[5] == pytest.approx(1.0 + 3e-3)
    assert h[6] == pytest.approx(np.sqrt(1e6 + 1) - 1 + 1e3)


@pytest.mark.parametrize("case", ["mismatch_fb_high", "mismatch_per_roller", "load_disturbance", "step"])
def test_final_scores_compose_a_case_as_r2r_eval_does(case):
    """A case that extends another (a mismatch case extends the step case) keeps what it extends:
    the final scores run the episodes `r2r eval case=<case>` runs."""
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.scoring import case_node

    node = case_node(case)
    assert node == compose("eval", [f"case={case}"]).case
    if case.startswith("mismatch"):
        assert [s["value"] for s in node.reference.steps] == [20.0, 40.0] and node.line.scale
