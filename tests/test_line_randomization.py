"""Domain randomisation of the simulated line (curriculum.line_randomization)."""

from __future__ import annotations

import numpy as np
import pytest

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import ReferenceDistribution, TaskSpec
from r2r_toolkit.training.curriculum import Curriculum, CurriculumError, LineRandomization, Phase

torch = pytest.importorskip("torch")

RANGES = (("E", (0.7, 1.3)), ("f_b", (0.7, 1.3)), ("J", (0.8, 1.2)))


def _trainer(out=None, total=600):
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    cur = Curriculum("dr", (Phase(1.0, ReferenceDistribution()),), line=LineRandomization(RANGES))
    sched = Schedule(total_timesteps=total, learning_starts=200, batch_size=32, eval_freq=300, n_eval_episodes=2,
                     checkpoint_freq=300, baselines=False)
    spec = TaskSpec(max_steps=100)
    return FastSACTrainer([RunSpec(4, cur)], PlantParams(), spec, schedule=sched, out_dir=out, verbose=0,
                          net_arch=(32, 32))


def test_draws_are_per_roller_within_ranges_and_e_is_line_wide():
    rng = np.random.default_rng(0)
    lr = LineRandomization(RANGES)
    draws = [lr.sample(rng, 3) for _ in range(200)]
    E = np.array([d["E"] for d in draws])
    fb, J = np.array([d["f_b"] for d in draws]), np.array([d["J"] for d in draws])
    assert E.shape == (200,) and fb.shape == J.shape == (200, 3)
    assert 0.7 <= E.min() and E.max() <= 1.3 and 0.8 <= J.min() and J.max() <= 1.2
    assert np.ptp(fb, axis=1).mean() > 0.1  # rollers drawn independently
    assert E.max() - E.min() > 0.5  # the range is covered


def test_each_training_episode_runs_a_new_line_with_the_design_feedforward():
    tr = _trainer()
    design = tr.plant
    seen = []
    for _ in range(350):  # three 100-step episodes and a half
        tr.step()
        seen.append(tr.lines[0].params.f_b[0])
    assert len(set(np.round(seen, 12))) == 4  # a new line at every reset, fixed within an episode
    line = tr.lines[0]
    assert line.design_params is design and line.params is not design
    from r2r_toolkit.plant.steady_state import feedforward_torque, steady_state_velocity

    T_ref = line.T_ref[0]
    expected = feedforward_torque(design, T_ref, steady_state_velocity(design, T_ref, line.v0[0]))
    np.testing.assert_allclose(line.u_ff[0], expected)
    assert tr.eval_lines[0].params is design  # selection episodes on the design line


def test_resume_restores_the_simulated_line(tmp_path):
    torch.set_num_threads(1)
    a = _trainer(out=tmp_path / "a")
    a.train()
    import shutil

    shutil.rmtree(tmp_path / "a" / "checkpoints" / "step_600")
    (tmp_path / "a" / "checkpoints" / "latest.json").write_text('{"step": 300, "folder": "step_300"}')
    c = _trainer(out=tmp_path / "a")
    assert c.resume() and c.t == 300
    c.train()
    assert a.line_scale == c.line_scale
    for x, y in zip(a.sac.actor.parameters(), c.sac.actor.parameters(), strict=True):
        assert torch.equal(x, y)


@pytest.mark.parametrize(("ranges", "match"), [((("L", (0.9, 1.1)),), "not randomisable"),
                                               ((("J", (0.0, 1.1)),), "0 < low <= high"),
                                               ((("J", (1.2, 1.1)),), "0 < low <= high")])
def test_bad_ranges_are_refused(ranges, match):
    cur = Curriculum("dr", (Phase(1.0, ReferenceDistribution()),), line=LineRandomization(ranges))
    with pytest.raises(CurriculumError, match=match):
        cur.validate((20.0, 40.0))
