"""The eighth round's probes: tools/abs_mpc.py's deadband, band and window; tools/mpc_teacher.py
(the teacher, the probe's replay, distillation); tools/score_actors.py; tools/lqr_sweep.py."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("cvxpy")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from abs_mpc import AbsErrorMPC  # noqa: E402
from mpc_teacher import BatchTeacher, Recorder, _Replay, distill  # noqa: E402
from plan_track import tuned_lqr_weights  # noqa: E402

from r2r_toolkit.controllers.mpc_cvxpy import CvxpyMPCController  # noqa: E402
from r2r_toolkit.envs.torch_line import TorchLineTask  # noqa: E402
from r2r_toolkit.plant import PlantParams  # noqa: E402
from r2r_toolkit.task import TaskSpec  # noqa: E402
from r2r_toolkit.task.references import ReferenceDistribution  # noqa: E402

STEPPY = ReferenceDistribution((25.0, 35.0), (0.009, 0.011), 1.0)


def _obs(spec: TaskSpec, seed: int = 0, rows: int = 3, off=(0.02, -0.03, 0.01)) -> torch.Tensor:
    """Observations of ``rows`` episodes' first states, tensions moved by ``off`` x 40 N."""
    line = TorchLineTask(PlantParams(), spec, STEPPY, num_envs=rows)
    obs = line.reset(np.random.default_rng(seed))
    obs[:, :3] += torch.tensor(off, dtype=obs.dtype)
    return obs


def test_a_deadband_or_a_band_above_every_error_leaves_the_quadratic_mpc():
    """With q = 1 and a deadband, or a quadratic band, wider than any error the absolute term is
    zero, so the MPC is the quadratic cvxpy MPC of the same weights; narrow ones act differently."""
    spec = TaskSpec(max_steps=60)
    w = tuned_lqr_weights()
    x = _obs(spec, off=(0.002, -0.003, 0.001))[0].numpy().astype(np.float32)  # 0.04-0.12 N: no action saturates
    quad = CvxpyMPCController(PlantParams(), spec, polish=False, tension_bounds=None, augment_ema=True, horizon=10, **w)
    wide = AbsErrorMPC(PlantParams(), spec, weight=10.0, quadratic=1.0, deadband=1e3, horizon=10, **w)
    narrow = AbsErrorMPC(PlantParams(), spec, weight=10.0, quadratic=1.0, deadband=0.1, horizon=10, **w)
    wide_band = AbsErrorMPC(PlantParams(), spec, weight=10.0, quadratic=1.0, band=1e3, horizon=10, **w)
    narrow_band = AbsErrorMPC(PlantParams(), spec, weight=10.0, quadratic=1.0, band=0.01, horizon=10, **w)
    for c in (quad, wide, narrow, wide_band, narrow_band):
        c.reset()
    a_quad = quad.act(x)
    assert np.abs(a_quad).max() < 1.0  # not at the bounds, where every cost gives the same action
    np.testing.assert_allclose(wide.act(x), a_quad, atol=2e-4)
    np.testing.assert_allclose(wide_band.act(x), a_quad, atol=2e-4)
    assert np.abs(narrow.act(x) - a_quad).max() > 5e-2
    assert np.abs(narrow_band.act(x) - a_quad).max() > 5e-2


def test_the_batch_teacher_acts_as_one_mpc_per_row_and_the_replay_repeats_it():
    spec = TaskSpec(max_steps=60)
    w = tuned_lqr_weights()
    obs = _obs(spec, rows=2)
    teacher = BatchTeacher(PlantParams(), spec, 2, 10.0, 1.5, 0.0, 0.0, 8)
    teacher.new_episodes()
    got = teacher(obs)
    for b in range(2):
        one = AbsErrorMPC(PlantParams(), spec, weight=10.0, step_weight=1.5, horizon=8, **w)
        one.reset()
        np.testing.assert_allclose(got[b].numpy(), one.act(obs[b].numpy().astype(np.float32)), atol=1e-6)
    assert len(teacher.history) == 1 and teacher.first[0] is not None
    replay = _Replay(teacher.history)
    assert torch.equal(replay(obs), got)


def test_distillation_moves_the_actor_from_the_feed_forward_toward_the_teacher(tmp_path, capsys):
    """Two DAgger rounds on a few short episodes: the fitted actor's error against the teacher's
    actions, on states the teacher visits, is well below the feed-forward's (zero action)."""
    import argparse

    from mpc_teacher import _trainer

    over = ["seed=3", "task.max_steps=40", "algo.selection_episodes=2"]
    a = argparse.Namespace(out=str(tmp_path), rounds=1, episodes=3, epochs=40, batch=64, lr=3e-3, horizon=8,
                           weight=10.0, step_weight=1.05, quadratic=0.0, deadband=0.0, case=None)
    distill(a, over)
    assert (tmp_path / "last_actor.npz").is_file() and (tmp_path / "distill.json").is_file()
    from r2r_toolkit.controllers.numpy_actor import NumpyActor

    actor = NumpyActor.load(tmp_path / "last_actor.npz")
    cfg, tr = _trainer(over)
    line = TorchLineTask(tr.plant, tr.spec, tr.curriculum.phases[-1].reference, num_envs=3)
    teacher = BatchTeacher(tr.plant, tr.spec, 3, 10.0, 1.05, 0.0, 0.0, 8)
    teacher.new_episodes()
    rec = Recorder(teacher, line)
    with torch.no_grad():
        tr.rollout(line, np.random.default_rng(11), actor=rec)
    x = torch.cat(rec.obs).numpy().astype(np.float32)
    y = torch.cat(teacher.history).numpy()
    fitted = float(np.mean((actor(x) - y) ** 2))
    assert fitted < 0.5 * float(np.mean(y**2))

    # tools/score_actors.py scores it beside the tuned LQR on a case's own episodes
    import score_actors

    score_actors.main([str(tmp_path), "--cases", "nominal"])
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| nominal |")]
    assert [r.split(" | ")[1] for r in rows] == ["lqr", tmp_path.name]
    assert rows[0].split(" | ")[3] != rows[1].split(" | ")[3]  # its own line MAE, not the LQR's


def test_a_window_prices_the_absolute_error_only_after_a_reference_change():
    """``window=W``: the quadratic MPC while the reference holds, the absolute-error MPC for the W
    steps after it changes."""
    spec = TaskSpec(max_steps=60)
    w = tuned_lqr_weights()
    x = _obs(spec, off=(0.002, -0.003, 0.001))[0].numpy().astype(np.float32)
    moved = x.copy()
    moved[6:9] += np.float32(0.05)  # the tension reference block: every span's reference 2 N higher
    quad = CvxpyMPCController(PlantParams(), spec, polish=False, tension_bounds=None, augment_ema=True, horizon=10, **w)
    plain = AbsErrorMPC(PlantParams(), spec, weight=10.0, horizon=10, **w)
    windowed = AbsErrorMPC(PlantParams(), spec, weight=10.0, window=2, horizon=10, **w)
    for c in (quad, plain, windowed):
        c.reset()
    np.testing.assert_allclose(windowed.act(x), quad.act(x), atol=2e-4)  # no change yet
    after = [windowed.act(moved) for _ in range(3)]  # the change, one step later, then outside the window
    plain.act(moved)
    quad.reset()
    want_quad = quad.act(moved)
    np.testing.assert_allclose(after[0], plain.act(moved), atol=2e-4)
    assert np.abs(after[0] - want_quad).max() > 5e-2
    np.testing.assert_allclose(after[2], want_quad, atol=2e-4)
    with pytest.raises(ValueError, match="window=2 with band"):  # outside the window large errors would go unpriced
        AbsErrorMPC(PlantParams(), spec, window=2, band=0.01, horizon=10, **w)


def test_the_lqr_sweep_marks_the_tuned_weight_and_scores_it_as_the_tuned_lqr(capsys):
    """tools/lqr_sweep.py: the row of the tuned weight is the tuned LQR's own score; another
    weight scores otherwise."""
    import lqr_sweep
    from plan_track import scores, tuned_lqr

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    lqr_sweep.main(["--values", "10000,40000", "--cases", "nominal"])
    rows = [r.split(" | ") for r in capsys.readouterr().out.splitlines() if r.startswith("| nominal |")]
    assert [r[1] for r in rows] == ["10000 (tuned)", "40000"]
    cfg = compose("eval", ["case=nominal"])
    e, _ = scores(cfg, {"lqr": tuned_lqr(cfg, plant_from_cfg(cfg.plant), task_from_cfg(cfg.task))})["lqr"]
    assert rows[0][3] == f"{e.mean():.5f}" and rows[1][3] != rows[0][3]
