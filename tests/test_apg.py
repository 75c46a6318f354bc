"""Analytic policy gradients (``algo=apg``): the gradient is the simulator's, the first policy is the
feed-forward, a few iterations learn, a resumed run is the same run, and the learner plugs into
``r2r train`` and ``r2r eval`` like the others."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from r2r_toolkit.config import compose
from r2r_toolkit.controllers.numpy_actor import NumpyActor
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.plant.dynamics import coefficients
from r2r_toolkit.task import TaskSpec
from r2r_toolkit.task.mismatch import simulated_line
from r2r_toolkit.task.references import ReferenceDistribution
from r2r_toolkit.training.apg.run import APG, iterations, trainer_from_cfg
from r2r_toolkit.training.apg.trainer import (
    APGSettings,
    APGTrainer,
    episode_objective,
    max_return,
    stacked_coefficients,
)
from r2r_toolkit.training.curriculum import Curriculum, Phase
from r2r_toolkit.training.learners import learner_for

ROOT = Path(__file__).resolve().parents[1]

STEPPY = ReferenceDistribution((25.0, 35.0), (0.009, 0.011), 0.5)


def _trainer(tmp_path=None, spec=None, iters=4, **kw):
    spec = spec or TaskSpec(max_steps=60)
    cur = Curriculum("one_phase", (Phase(end=1.0, reference=STEPPY),))
    s = APGSettings(seed=3, iterations=iters, num_envs=6, selection_episodes=4, eval_every=2, checkpoint_every=2, **kw)
    return APGTrainer(PlantParams(), spec, cur, s, tmp_path, verbose=0)


def test_the_gradient_is_the_simulators():
    """d(objective)/d(output weights) along a direction, by autograd through the rollout, equals
    central finite differences (the output bias cancels in the anchored actor: its gradient is 0)."""
    tr = _trainer(spec=TaskSpec(max_steps=40), out_scale=0.05)
    w = tr.actor.layers[-1].weight

    def objective() -> torch.Tensor:
        return episode_objective(tr.rollout(tr.line, np.random.default_rng(11)), tr.spec, "return")

    tr.line.set_reference(STEPPY)
    loss = objective()
    grad, bias_grad = torch.autograd.grad(loss, (w, tr.actor.layers[-1].bias))
    assert float(bias_grad.abs().max()) < 1e-6 * float(grad.abs().max())
    d = torch.randn(w.shape, generator=torch.Generator().manual_seed(1))
    h = 1e-3
    with torch.no_grad():
        w += h * d
        up = objective()
        w -= 2 * h * d
        down = objective()
        w += h * d
    fd = float(up - down) / (2 * h)
    assert float((grad * d).sum()) == pytest.approx(fd, rel=0.02)
    assert abs(fd) > 1e-3  # the direction matters: the test is not 0 == 0


def test_the_first_policy_is_the_feed_forward_and_the_objective_is_bounded():
    tr = _trainer()
    mean, _ = tr.evaluate()
    assert mean == pytest.approx(tr.baseline_returns()["feedforward"], rel=1e-5)
    R = torch.tensor([max_return(tr.spec), -50.0])
    assert torch.isfinite(episode_objective(R, tr.spec, "log_cost"))
    worse = episode_objective(torch.tensor([max_return(tr.spec), -60.0]), tr.spec, "log_cost")
    assert worse > episode_objective(R, tr.spec, "log_cost")


def test_a_few_iterations_learn(tmp_path):
    tr = _trainer(tmp_path, iters=8, out_gain=1.5, final_learning_rate=1e-2)
    summary = tr.train()
    curve = tr.curve
    assert curve[0]["eval_mean_reward"] == pytest.approx(curve[0]["feedforward_eval_reward"], rel=1e-5)
    assert summary["best_eval_mean_reward"] > curve[0]["eval_mean_reward"] + 0.2 * abs(curve[0]["eval_mean_reward"])
    for name in ("best_actor.npz", "last_actor.npz", "curve.csv", "summary.json"):
        assert (tmp_path / name).is_file()
    # the saved actor is the trained one: the numpy actor acts as the torch actor, its gain and clip included
    obs = tr.selection.reset(np.random.default_rng(0))
    obs[:, :3] += torch.tensor([0.5, -0.5, 0.0])  # far off the reference: some actions at the bounds
    with torch.no_grad():
        want = tr.actor(obs).numpy()
    got = NumpyActor.load(tmp_path / "last_actor.npz")(obs.numpy())
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert np.abs(got).max() <= 1.0


def test_the_linear_path_starts_at_the_feed_forward_learns_and_exports(tmp_path):
    tr = _trainer(tmp_path, iters=4, linear_path=True, final_learning_rate=1e-2)
    tr.train()
    assert tr.curve[0]["eval_mean_reward"] == pytest.approx(tr.curve[0]["feedforward_eval_reward"], rel=1e-5)
    W = tr.actor.linear.weight.detach().numpy()
    assert np.abs(W).max() > 0  # the linear path is trained
    obs = tr.selection.reset(np.random.default_rng(1))
    obs[:, :3] += torch.tensor([0.05, -0.05, 0.0])
    with torch.no_grad():
        want = tr.actor(obs).numpy()
    actor = NumpyActor.load(tmp_path / "last_actor.npz")
    np.testing.assert_allclose(actor(obs.numpy()), want, atol=1e-5)
    # the linear path alone moves the action: without it the export differs
    actor.W_linear = None
    assert np.abs(actor(obs.numpy()) - want).max() > 1e-4


def test_a_run_starts_from_a_saved_actor_and_trains_on_from_it(tmp_path):
    trained = _trainer(tmp_path / "first", iters=4, linear_path=True, final_learning_rate=1e-2)
    trained.train()
    path = tmp_path / "first" / "last_actor.npz"
    start = _trainer(tmp_path / "second", iters=2, linear_path=True, init_actor=str(path))
    fresh = _trainer(iters=2, linear_path=True)
    obs = start.selection.reset(np.random.default_rng(2))
    obs[:, :3] += torch.tensor([0.05, -0.05, 0.02])
    with torch.no_grad():
        want = trained.actor(obs)
        np.testing.assert_allclose(start.actor(obs).numpy(), want.numpy(), atol=1e-6)  # the saved policy, exactly
        assert float((fresh.actor(obs) - want).abs().max()) > 1e-3  # not the feed-forward a fresh run starts at
    summary = start.train()
    assert start.curve[0]["eval_mean_reward"] == pytest.approx(trained.curve[-1]["eval_mean_reward"], rel=1e-6)
    assert summary["init_actor"] == str(path) and trained.train()["init_actor"] is None
    with pytest.raises(ValueError, match="layer 0 is"):
        _trainer(iters=2, linear_path=True, net_arch=(16, 16), init_actor=str(path))
    with pytest.raises(ValueError, match="linear path"):
        _trainer(iters=2, linear_path=False, init_actor=str(path))


def _gain_per_newton(tr) -> float:
    """Largest gain of the linear path on a tension error, per newton, pre-tanh."""
    W = tr.actor.linear.weight.detach().numpy()[:, 12:15]  # the tension-error block of 7N+1 (N = 3)
    return float(np.abs(W * tr.actor._scale.numpy()[12:15]).max() / tr.spec.T_range)


def test_linear_units_set_how_fast_the_gain_grows_and_export_exactly(tmp_path):
    coarse = _trainer(tmp_path / "coarse", iters=4, linear_path=True, linear_tension_error=1.0)
    coarse.train()
    fine = _trainer(tmp_path / "fine", iters=4, linear_path=True, linear_tension_error=0.01)
    fine.train()
    assert _gain_per_newton(fine) > 10 * _gain_per_newton(coarse)
    obs = fine.selection.reset(np.random.default_rng(1))
    obs[:, 12:15] += torch.tensor([1e-3, -2e-3, 5e-4])  # tension errors of a few mN (scaled by T_range)
    with torch.no_grad():
        want = fine.actor(obs).numpy()
    np.testing.assert_allclose(NumpyActor.load(tmp_path / "fine" / "last_actor.npz")(obs.numpy()), want, atol=1e-5)


def test_linear_units_default_to_the_networks():
    a = _trainer(iters=2, linear_path=True, linear_tension_error=None, linear_velocity_error=None, tension_error=0.5)
    b = _trainer(iters=2, linear_path=True, linear_tension_error=0.5, linear_velocity_error=1e-4, tension_error=0.5)
    a.train(), b.train()
    assert torch.equal(a.actor.linear.weight, b.actor.linear.weight)


@pytest.mark.parametrize("select_on", ["objective", "return"])
def test_the_best_model_is_the_best_selection_score(tmp_path, select_on):
    """The best model is the evaluation of highest score: the mean return (``return``) or the negated
    log-cost of the same episodes (``objective``), which is not the mean return."""
    tr = _trainer(tmp_path, iters=6, select_on=select_on)
    summary = tr.train()
    scores = [r["selection_score"] for r in tr.curve]
    means = [r["eval_mean_reward"] for r in tr.curve]
    i = int(np.argmax(scores))
    assert tr.best == scores[i] and summary["best_eval_mean_reward"] == means[i]
    assert summary["best_timesteps"] == tr.curve[i]["timesteps"] and summary["select_on"] == select_on
    if select_on == "return":
        assert scores == means
    else:
        tr.evaluate()  # the last model again: its score is the negated log-cost of its returns
        want = -float(episode_objective(tr._last_selection_returns, tr.spec, "log_cost"))
        assert scores[-1] == pytest.approx(want, rel=1e-6) and scores != means
    best = NumpyActor.load(tmp_path / "best_actor.npz")
    again = _trainer(iters=6, select_on=select_on)
    for _ in range(tr.best_it):
        again.iteration()
    obs = tr.selection.reset(np.random.default_rng(1))
    with torch.no_grad():
        np.testing.assert_allclose(best(obs.numpy()), again.actor(obs).numpy(), atol=1e-5)


def test_the_log_cost_offset_moves_the_episode_weights_from_relative_gains_to_the_return():
    """d loss / d R_e is -1 / (B (R_max + c - R_e)): with the default c two episodes pull by the
    inverse of their shortfalls, with c far above both nearly alike, as the plain return's."""
    spec = TaskSpec(max_steps=60)
    R = torch.tensor([max_return(spec) - 0.01, max_return(spec) - 1000.0], dtype=torch.float64, requires_grad=True)
    ratios = {}
    for c in (1e-3, 10.0, 1e6):
        (g,) = torch.autograd.grad(episode_objective(R, spec, "log_cost", c), R)
        np.testing.assert_allclose(g.numpy(), -0.5 / (np.array([0.01, 1000.0]) + c), rtol=1e-9)
        ratios[c] = float(g[0] / g[1])
    assert ratios[1e-3] == pytest.approx(1000.001 / 0.011, rel=1e-9)
    assert ratios[1e-3] > ratios[10.0] > ratios[1e6] and ratios[1e6] == pytest.approx(1.0, abs=1e-3)
    with torch.no_grad():
        assert float(episode_objective(R, spec, "log_cost")) == float(episode_objective(R, spec, "log_cost", 1e-3))


def test_a_log_cost_offset_schedule_is_geometric_and_the_selection_uses_its_end():
    tr = _trainer(iters=5, log_cost_offset=1.0, log_cost_offset_final=1e4)
    np.testing.assert_allclose([tr.log_cost_offset(i) for i in range(5)], [1.0, 10.0, 100.0, 1e3, 1e4], rtol=1e-12)
    assert _trainer(iters=5, log_cost_offset=3.0).log_cost_offset(4) == 3.0  # no schedule: constant
    R = torch.tensor([max_return(tr.spec) - 0.5, max_return(tr.spec) - 2000.0])
    assert tr.selection_score(R) == pytest.approx(-float(episode_objective(R, tr.spec, "log_cost", 1e4)), rel=1e-12)


def test_selection_on_the_training_objective_counts_the_absolute_term_and_the_curve_does_not():
    """``select_on=training`` scores the selection episodes with the absolute tension term, as the
    run trains; the curve's reward stays the paper's, equal to an evaluation without the term."""
    kw = {"tension_abs_weight": 50.0, "tension_abs_deadband": 0.0, "objective": "return"}
    tr = _trainer(iters=2, select_on="training", **kw)
    plain = _trainer(iters=2, select_on="return", **kw)
    for t in (tr, plain):
        t.iteration()
    mean, std = tr.evaluate()
    want_mean, want_std = plain.evaluate()
    assert (mean, std) == pytest.approx((want_mean, want_std), rel=1e-9)  # the curve: the paper's reward
    with_term = tr._last_selection_returns
    assert float((plain._last_selection_returns - with_term).min()) > 1e-3  # the term costs every episode
    assert tr.selection_score(with_term) == pytest.approx(float(with_term.mean()), rel=1e-9)
    assert tr.selection_score(with_term) < plain.selection_score(plain._last_selection_returns)


@pytest.mark.parametrize("kw", [{}, {"polyak": 0.5}, {"backtracking": 3, "learning_rate": 0.1}],
                         ids=["plain", "polyak", "backtracking"])
def test_resume_continues_the_same_run(tmp_path, kw):
    whole = _trainer(tmp_path / "whole", iters=4, **kw)
    done = whole.train()
    part = _trainer(tmp_path / "part", iters=4, **kw)
    assert part.train(until=2)["paused"] and not (tmp_path / "part" / "last_actor.npz").exists()
    again = _trainer(tmp_path / "part", iters=4, **kw)
    assert again.resume() and again.it == 2
    resumed = again.train()
    for a, b in zip([*whole.actor.parameters(), *whole.deployed.parameters()],
                    [*again.actor.parameters(), *again.deployed.parameters()], strict=True):
        assert torch.equal(a, b)
    assert [r["eval_mean_reward"] for r in whole.curve] == [r["eval_mean_reward"] for r in again.curve]
    for key in ("undone_updates", "mean_step_fraction"):
        assert resumed[key] == done[key]
    if kw.get("backtracking"):
        assert done["mean_step_fraction"] < 1.0  # the test's step size makes it backtrack


def test_the_polyak_average_is_what_is_evaluated_and_saved(tmp_path):
    """With polyak the deployed actor is the running average of the iterates: the first evaluation
    is still the feed-forward, the average differs from the last iterate, and last_actor.npz is it."""
    tr = _trainer(tmp_path, iters=3, polyak=0.5, final_learning_rate=1e-2)
    start = [p.detach().clone() for p in tr.actor.parameters()]
    iterates = []
    orig = tr.opt.step

    def step_and_record(*a, **k):
        out = orig(*a, **k)
        iterates.append([p.detach().clone() for p in tr.actor.parameters()])
        return out

    tr.opt.step = step_and_record
    tr.train()
    assert tr.curve[0]["eval_mean_reward"] == pytest.approx(tr.curve[0]["feedforward_eval_reward"], rel=1e-5)
    want = start
    for it in iterates:  # avg <- 0.5 avg + 0.5 iterate, after every update
        want = [0.5 * w + 0.5 * p for w, p in zip(want, it, strict=True)]
    for w, got in zip(want, tr.deployed.parameters(), strict=True):
        torch.testing.assert_close(got.detach(), w)
    assert not all(torch.equal(a, b) for a, b in zip(tr.actor.parameters(), tr.deployed.parameters(), strict=True))
    saved = NumpyActor.load(tmp_path / "last_actor.npz")
    np.testing.assert_allclose(saved.W[-1], tr.deployed.layers[-1].weight.detach().numpy().T, rtol=1e-6)


def test_randomised_lines_step_each_line_with_its_own_coefficients():
    design = PlantParams()
    other = simulated_line(design, {"f_b": [1.3, 0.7, 1.1], "J": [0.8, 1.2, 1.0], "E": 0.9})
    like = torch.zeros(2, 3, dtype=torch.float64)
    c = stacked_coefficients([design, other], like)
    for row, p in enumerate((design, other)):
        one = coefficients(p, like=like)
        for k in ("EA_over_L", "inv_L", "R2_over_J", "f_over_J", "R_over_J"):
            assert torch.equal(getattr(c, k)[row], getattr(one, k))
    assert not torch.equal(c.f_over_J[0], c.f_over_J[1])


def test_the_learner_is_one_module_and_a_conf_entry():
    cfg = compose("train", ["algo=apg"])
    assert learner_for(cfg.algo) is APG
    APG.validate(cfg)
    assert iterations(cfg.algo, 500) == 100
    tr = trainer_from_cfg(cfg, None)
    assert tr.s.iterations == 100 and tr.s.num_envs == 64 and tr.s.objective == "log_cost"
    assert tr.s.log_cost_offset == 1e-3 and tr.s.select_on == "objective" and tr.s.tension_abs_weight == 0


def test_the_line_mae_variant_is_apg_with_its_stated_objective():
    """``algo=apg_line_mae`` is the same learner with the options its conf file states."""
    cfg = compose("train", ["algo=apg_line_mae"])
    assert learner_for(cfg.algo) is APG and cfg.algo.label == "apg_line_mae"
    APG.validate(cfg)
    s = trainer_from_cfg(cfg, None).s
    assert (s.objective, s.log_cost_offset, s.backtracking, s.select_on) == ("log_cost", 3000.0, 4, "training")
    assert (s.log_cost_offset_final, s.learning_rate, s.final_learning_rate, s.polyak) == (1e6, 1e-2, 1e-2, 0.9)
    assert (s.tension_abs_weight, s.tension_abs_deadband, s.tension_abs_step_weight) == (1e4, 0.01, 1.05)
    assert (s.net_arch, s.linear_path, s.iterations) == ((64, 64), True, 100)  # the rest is apg's


@pytest.mark.slow
def test_r2r_train_then_eval_an_apg_run(tmp_path):
    """``r2r train algo=apg`` writes a run whose final table holds the LQR beside both models, and
    ``r2r eval controller=sac checkpoint=<run dir>`` scores it."""
    run = tmp_path / "run"
    args = [sys.executable, "-m", "r2r_cli.main", "train", "algo=apg", "seed=5", "algo.total_timesteps=12000",
            "algo.num_envs=8", "algo.eval_every=1", "algo.selection_episodes=4", "final_eval.n_episodes=2",
            "final_eval.baselines=[lqr]", "progress_bar=false", f"hydra.run.dir={run}"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    scores = json.loads((run / "final_scores.json").read_text())
    assert set(scores) == {"nominal", "step"}
    assert set(scores["step"]["models"]) == {"best", "last"} and "lqr" in scores["step"]["baselines"]
    curve = (run / "curve.csv").read_text().splitlines()
    assert len(curve) == 1 + 4  # header, the first actor and three iterations
    ev = subprocess.run([sys.executable, "-m", "r2r_cli.main", "eval", "case=nominal", "controller=sac",
                         f"checkpoint={run}", "controller.model=last", "case.n_episodes=1",
                         f"hydra.run.dir={tmp_path / 'eval'}"], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert ev.returncode == 0, ev.stderr[-2000:]
    assert (tmp_path / "eval" / "metrics.json").is_file()
    rep = subprocess.run([sys.executable, "-m", "r2r_cli.main", "report", f"runs=[{run}]", f"out={tmp_path / 'rep'}",
                          "baselines=[lqr]"], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert rep.returncode == 0, rep.stderr[-2000:]
    assert "apg" in (tmp_path / "rep" / "tables" / "table3_step.md").read_text()
    assert (tmp_path / "rep" / "figures" / "step_tension.png").is_file()  # the apg model's trajectories found
    # the reward split of tools/reward_terms.py adds up to the reward each controller's episodes earned
    terms = subprocess.run([sys.executable, str(ROOT / "tools" / "reward_terms.py"), str(run / "final_eval" / "step")],
                           capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert terms.returncode == 0, terms.stderr[-2000:]
    rows = {r.split()[0]: [float(x) for x in r.split()[1:]] for r in terms.stdout.splitlines()[2:]}
    assert set(rows) == {"apg", "apg_last", "lqr"}
    for total, recorded in (r[-2:] for r in rows.values()):
        assert total == pytest.approx(recorded, rel=1e-5)


def test_episodes_ended_at_a_hard_limit_leave_the_gradient_finite():
    """Lines that hit a hard limit are parked on their reference: their later rewards do not count
    and no inf or NaN reaches the update (an unstable actor on a tight limit ends most episodes)."""
    spec = TaskSpec(max_steps=80, tension_hard_limits=(0.0, 33.0))
    tr = _trainer(spec=spec, out_scale=1.0)
    with torch.no_grad():
        tr.actor.layers[-1].weight.mul_(50.0)  # a violent actor
    tr.line.set_reference(STEPPY)
    ret = tr.rollout(tr.line, np.random.default_rng(4))
    assert bool(torch.isfinite(ret).all())
    assert 0 < tr.last_ended < 6  # some episodes ended at the limit, some ran to the end
    episode_objective(ret, spec, "log_cost").backward()
    grads = [p.grad for p in tr.actor.parameters() if p.grad is not None]
    assert grads and all(bool(torch.isfinite(g).all()) for g in grads)


def test_a_parked_line_sits_on_its_reference_and_the_others_run_on():
    tr = _trainer()
    line = tr.line
    line.reset(np.random.default_rng(0))
    line.T = line.T + 1e6  # far outside any limit
    before = line.T.clone()
    dead = torch.tensor([True, False, True, False, False, False])
    APGTrainer._park(line, dead)
    k = line.k.clamp(max=line.spec.max_steps - 1)
    assert torch.equal(line.T[dead], line.T_ref[torch.arange(6), k][dead])
    assert torch.equal(line.T[~dead], before[~dead])
    assert bool((line.a_filt[dead] == 0).all())


def test_a_bptt_window_cuts_the_gradient_of_earlier_actions():
    """With a window of W steps the return is the same number and the gradient differs (the
    later rewards no longer reach the earlier actions)."""
    spec = TaskSpec(max_steps=40)
    whole, cut = _trainer(spec=spec, out_scale=0.05), _trainer(spec=spec, out_scale=0.05, bptt_window=10)
    grads = []
    for tr in (whole, cut):
        tr.line.set_reference(STEPPY)
        ret = tr.rollout(tr.line, np.random.default_rng(2))
        episode_objective(ret, spec, "return").backward()
        grads.append((float(ret.detach().sum()), tr.actor.layers[-1].weight.grad.clone()))
    assert grads[0][0] == pytest.approx(grads[1][0], rel=1e-6)
    assert not torch.allclose(grads[0][1], grads[1][1])


def test_grad_decay_keeps_the_return_and_goes_from_the_exact_to_the_one_step_gradient():
    """grad_decay scales only what flows back through the state: near 0 the gradient is the one-step
    (window 1) gradient, in between it is neither, and the return is the same number throughout."""
    spec = TaskSpec(max_steps=40)
    runs = {"exact": {}, "tiny": {"grad_decay": 1e-9}, "half": {"grad_decay": 0.5}, "one_step": {"bptt_window": 1}}
    out = {}
    for name, kw in runs.items():
        tr = _trainer(spec=spec, out_scale=0.05, **kw)
        tr.line.set_reference(STEPPY)
        ret = tr.rollout(tr.line, np.random.default_rng(2))
        episode_objective(ret, spec, "return").backward()
        out[name] = (float(ret.detach().sum()), torch.cat([p.grad.flatten() for p in tr.actor.parameters()]))
    for name in runs:
        assert out[name][0] == pytest.approx(out["exact"][0], rel=1e-6)
    torch.testing.assert_close(out["tiny"][1], out["one_step"][1], rtol=1e-4, atol=1e-6)
    for other in ("exact", "one_step"):
        assert not torch.allclose(out["half"][1], out[other][1], rtol=1e-3)


def test_state_grad_clip_is_exact_below_its_norm_and_cuts_each_episode_alone():
    """A clip no gradient reaches leaves the exact gradient; a tight one changes it and is counted;
    the return is the same number throughout; and the clip acts on each episode alone."""
    spec = TaskSpec(max_steps=40)

    def grad(kw, rows=None):
        tr = _trainer(spec=spec, out_scale=0.05, **kw)
        tr.line.set_reference(STEPPY)
        ret = tr.rollout(tr.line, np.random.default_rng(2))
        (ret if rows is None else ret[rows]).sum().backward()
        return float(ret.detach().sum()), torch.cat([p.grad.flatten() for p in tr.actor.parameters()]), tr

    r0, g0, _ = grad({})
    r1, g1, tr1 = grad({"state_grad_clip": 1e30})
    assert r1 == pytest.approx(r0, rel=1e-6) and tr1.state_grad_stats["clipped"] == 0
    torch.testing.assert_close(g1, g0)
    big = tr1.state_grad_stats["max_norm"]
    r2, g2, tr2 = grad({"state_grad_clip": 1e-3 * big})
    assert r2 == pytest.approx(r0, rel=1e-6) and tr2.state_grad_stats["clipped"] > 0
    assert not torch.allclose(g2, g0, rtol=1e-3)
    # per episode: with the clip, the batch's gradient is the sum of each episode's own clipped gradient
    # (a clip of the batch's norm would not split so); some are clipped, not all
    c = 0.05 * big
    per_row = sum(grad({"state_grad_clip": c}, rows=[i])[1] for i in range(tr1.s.num_envs))
    _, whole, tw = grad({"state_grad_clip": c})
    torch.testing.assert_close(whole, per_row, rtol=1e-4, atol=1e-5 * float(whole.abs().max()))  # float32 sums
    assert 0 < tw.state_grad_stats["clipped"] < tw.state_grad_stats["rows"]


def _objective_on(tr, state) -> float:
    """The objective of ``tr``'s actor on the episodes drawn from generator state ``state``."""
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    with torch.no_grad():
        return float(episode_objective(tr.rollout(tr.line, rng), tr.spec, tr.s.objective))


def test_backtracking_never_keeps_a_step_that_worsens_its_own_episodes():
    """With a step size far too large, Adam's full step worsens the iteration's own episodes; with
    backtracking the step kept is the first halving that does not, and a step no allowed halving
    mends is undone (the weights as they were) and counted."""
    spec = TaskSpec(max_steps=40)

    def one_iteration(lr, **kw):
        tr = _trainer(spec=spec, out_scale=0.05, learning_rate=lr, final_learning_rate=lr, **kw)
        tr._set_phase()
        state = dict(tr.env_rng.bit_generator.state)
        before = _objective_on(tr, state)
        w0 = [p.detach().clone() for p in tr.actor.parameters()]
        stats = tr.iteration()
        same = all(torch.equal(p, q) for p, q in zip(tr.actor.parameters(), w0, strict=True))
        return tr, stats, before, _objective_on(tr, state), same

    _, plain, before, after, _ = one_iteration(0.1)
    assert plain["step_fraction"] is None and after > before  # the full step makes them worse
    tr, back, before_b, after_b, same = one_iteration(0.1, backtracking=8)
    assert before_b == before and after_b < before_b and not same
    assert back["step_fraction"] in [0.5 ** j for j in range(1, 9)] and tr.undone == 0
    tr, undone, _, after_u, same = one_iteration(1.0, backtracking=1)
    assert undone["step_fraction"] == 0.0 and tr.undone == 1 and same and after_u == before


def test_the_absolute_tension_term_shapes_the_training_return_only():
    """tension_abs_weight subtracts scale w_T k mean_i max(|e_i| - d, 0) a step from the training
    rollouts' return: linear in k, nothing when every error is inside the deadband, and never in
    the rollouts that score (selection)."""
    spec = TaskSpec(max_steps=40)

    def returns(training, **kw):
        tr = _trainer(spec=spec, out_scale=0.05, **kw)
        tr.line.set_reference(STEPPY)
        with torch.no_grad():
            return tr.rollout(tr.line, np.random.default_rng(2), training=training).double()

    plain = returns(False)
    torch.testing.assert_close(returns(True), plain)  # k = 0: the reward alone
    one = plain - returns(True, tension_abs_weight=1.0, tension_abs_deadband=0.0)
    two = plain - returns(True, tension_abs_weight=2.0, tension_abs_deadband=0.0)
    assert bool((one > 0).all())
    torch.testing.assert_close(two, 2 * one, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(returns(True, tension_abs_weight=2.0, tension_abs_deadband=1e6), plain)
    torch.testing.assert_close(returns(False, tension_abs_weight=2.0, tension_abs_deadband=0.0), plain)


def test_the_velocity_weight_scale_shapes_the_training_return_by_the_velocity_term_alone():
    """velocity_weight_scale m adds (m - 1) times the reward's velocity term to the training return:
    affine in m through the reward at m = 1, the paper's returns kept beside it, never in the
    selection's rollouts."""
    spec = TaskSpec(max_steps=40)

    def returns(training, **kw):
        tr = _trainer(spec=spec, out_scale=0.05, **kw)
        tr.line.set_reference(STEPPY)
        with torch.no_grad():
            ret = tr.rollout(tr.line, np.random.default_rng(2), training=training).double()
        return ret, tr.last_paper_returns.double()

    plain, _ = returns(False)
    big, paper_big = returns(True, velocity_weight_scale=1001.0)  # the term is small: scaled to stand out
    bigger, paper_bigger = returns(True, velocity_weight_scale=2001.0)
    torch.testing.assert_close(returns(True, velocity_weight_scale=1.0)[0], plain)
    assert bool((big < plain).all())
    torch.testing.assert_close(plain - bigger, 2 * (plain - big), rtol=1e-3, atol=1e-4)
    torch.testing.assert_close(paper_big, plain)
    torch.testing.assert_close(paper_bigger, plain)
    torch.testing.assert_close(returns(False, velocity_weight_scale=2001.0)[0], plain)


def test_the_absolute_term_weighs_the_stepped_sections_by_the_step_weight():
    """tension_abs_step_weight multiplies the absolute term of the sections whose reference steps in
    the episode: episodes without a step keep their return, stepped ones lose more, and the added
    penalty is linear in the weight."""
    spec = TaskSpec(max_steps=40)

    def returns(**kw):
        tr = _trainer(spec=spec, out_scale=0.05, tension_abs_weight=1.0, tension_abs_deadband=0.0, **kw)
        tr.line.set_reference(STEPPY)
        with torch.no_grad():
            ret = tr.rollout(tr.line, np.random.default_rng(2), training=True).double()
        stepped = ((tr.line.T_ref.amax(1) - tr.line.T_ref.amin(1)) > 1e-9).any(-1)
        return ret, stepped

    one, stepped = returns()
    three, same = returns(tension_abs_step_weight=3.0)
    five, _ = returns(tension_abs_step_weight=5.0)
    assert bool(torch.equal(stepped, same)) and 0 < int(stepped.sum()) < len(stepped)
    torch.testing.assert_close(three[~stepped], one[~stepped])
    assert bool((three[stepped] < one[stepped]).all())
    torch.testing.assert_close(one - five, 2 * (one - three), rtol=1e-4, atol=1e-6)


def test_the_gradient_instrument_prints_every_iteration():
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "apg_gradients.py"), "--iterations", "2", "seed=1",
                          "algo.num_envs=2"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [line.split() for line in out.stdout.splitlines()[1:3]]
    assert [r[0] for r in rows] == ["0", "1"] and all(float(r[2]) > 0 for r in rows)
    assert "updates skipped (non-finite gradient): 0" in out.stdout


def test_the_adjoint_instrument_replays_the_iteration_it_stopped_at():
    """tools/apg_adjoint.py stops at the first iteration over its threshold, replays its episodes and
    prints one row per episode: a positive adjoint, and the LQR's and lqr_reward's closed loops on
    the design line stable (spectral radius below 1)."""
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "apg_adjoint.py"), "--iterations", "1",
                          "--threshold", "0", "--top", "1", "seed=1", "algo.num_envs=3"],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.splitlines()
    rows = [line.split() for line in lines[lines.index(next(x for x in lines if x.startswith("episode"))) + 1:]]
    assert sorted(int(r[0]) for r in rows) == [0, 1, 2]
    for r in rows:
        assert float(r[1]) > 0 and r[6:8] == ["design", "line"] and 0 < float(r[8]) < 1 and 0 < float(r[9]) < 1


def test_the_linear_gain_tool_recovers_a_known_linear_law():
    """tools/linear_gain.py's Jacobian of an actor whose only path is a known linear law is that law."""
    sys.path.insert(0, str(ROOT / "tools"))
    from linear_gain import actor_gain

    spec, plant = TaskSpec(), PlantParams()
    tr = _trainer(iters=1, linear_path=True, spec=spec)
    rng = np.random.default_rng(0)
    L = 0.01 * rng.standard_normal(tr.actor.linear.weight.shape)
    with torch.no_grad():
        tr.actor.linear.weight.copy_(torch.as_tensor(L, dtype=torch.float32))
    actor = NumpyActor(tr.actor.numpy_weights())
    K = actor_gain(actor, plant, spec, np.full(3, 30.0), 0.01)
    # a = out_gain tanh(L s) ~ out_gain L s near 0: the expected gain on z from the feature scales
    s = tr.actor._scale.numpy().astype(np.float64)
    n = 3
    dz = np.zeros((7 * n + 1, 3 * n))  # d(scaled obs - anchor) / dz
    for i in range(n):
        dz[i, i] = 1.0  # (T - T_nominal) / T_range, anchored: (T - T_ref) / T_range
        dz[n + i, n + i] = 1.0
        dz[4 * n + i, i] = -spec.error_gain
        dz[5 * n + i, n + i] = -spec.error_gain
        dz[6 * n + i, 2 * n + i] = 1.0
    want = -tr.actor.out_gain * L @ (s[:, None] * dz)
    np.testing.assert_allclose(K, want, rtol=2e-3, atol=1e-6)


def test_the_mismatch_table_counts_the_cases_against_the_lqr(tmp_path):
    """tools/mismatch_scores.py: section 2 and line MAE at or below the LQR counted per run, the
    line MAE's excess named with its percentage, a run without final scores refused."""
    def summary(s2, line, reward=1.0):
        return {"tension_mae_s2": {"mean": s2}, "step_mae": {"mean": s2}, "tension_mae": {"mean": line},
                "episode_reward": {"mean": reward}}

    lqr = summary(1.0, 1.0)
    cases = {"nominal": (1.0, 0.5), "step": (1.0, 0.9), "mismatch_a": (0.9, 0.99), "mismatch_b": (0.95, 1.002),
             "load_disturbance": (1.1, 0.9)}
    fs = {c: {"models": {"last": {"summary": summary(*v)}, "best": {"summary": summary(*v)}},
              "baselines": {"lqr": lqr}} for c, v in cases.items()}
    run = tmp_path / "s1"
    run.mkdir()
    (run / "final_scores.json").write_text(json.dumps(fs))
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "mismatch_scores.py"), str(run)],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    row = next(line for line in out.stdout.splitlines() if line.startswith("| s1 "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "2/3" and cells[4] == "2/3" and cells[5] == "b +0.20 %"
    (tmp_path / "empty").mkdir()
    bad = subprocess.run([sys.executable, str(ROOT / "tools" / "mismatch_scores.py"), str(tmp_path / "empty")],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert bad.returncode != 0 and "no final scores" in bad.stderr


def test_the_mismatch_intervals_judge_the_iqm_interval_against_the_lqr(tmp_path):
    """``tools/mismatch_scores.py --intervals``: one row per case and metric over the runs, the IQM
    against the LQR in percent, the interval judged whole, the runs at or below counted."""
    def summary(s2, line):
        return {"tension_mae_s2": {"mean": s2}, "step_mae": {"mean": s2}, "tension_mae": {"mean": line},
                "episode_reward": {"mean": 1.0}}

    lqr = summary(1.0, 1.0)
    runs = []
    for i, (s2, line) in enumerate([(0.90, 0.99), (0.91, 0.995), (0.92, 1.01), (0.93, 0.98), (0.94, 0.985)]):
        fs = {c: {"models": {"last": {"summary": summary(s2, line)}, "best": {"summary": summary(s2, line)}},
                  "baselines": {"lqr": lqr}} for c in ("nominal", "step", "mismatch_a")}
        run = tmp_path / f"s{i}"
        run.mkdir()
        (run / "final_scores.json").write_text(json.dumps(fs))
        runs.append(str(run))
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "mismatch_scores.py"), "--intervals", *runs],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    rows = {tuple(c.strip() for c in line.strip("|").split("|")[:2]): [c.strip() for c in line.strip("|").split("|")]
            for line in out.stdout.splitlines() if line.startswith("| mismatch_a ")}
    s2, line = rows[("mismatch_a", "section 2")], rows[("mismatch_a", "line")]
    assert s2[3] == "1.00000" and s2[5] == "yes" and s2[6] == "5/5"
    assert float(s2[4].split()[0]) == pytest.approx(-8.0, abs=0.01)  # the IQM of 0.91-0.93: 0.92
    assert line[6] == "4/5" and line[5] == "no"  # the run at 1.01 puts the interval's top above 1
