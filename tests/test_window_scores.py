"""tools/window_scores.py: the time windows' shares add up to the line MAE the harness reports."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from plan_track import tuned_lqr  # noqa: E402
from window_scores import main, window_shares  # noqa: E402

from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg  # noqa: E402
from r2r_toolkit.evaluation.harness import case_env  # noqa: E402
from r2r_toolkit.evaluation.metrics import episode_metrics, summarise  # noqa: E402
from r2r_toolkit.evaluation.rollout import rollout  # noqa: E402


@pytest.fixture(scope="module")
def lqr_step():
    cfg = compose("eval", ["case=step", "case.n_episodes=2"])
    env, plant, _ = case_env(cfg)
    ctrl = tuned_lqr(cfg, plant_from_cfg(cfg.plant), task_from_cfg(cfg.task))
    return rollout(env, ctrl, 2, int(cfg.case.seed)), plant.n_sections


def test_the_windows_add_up_to_the_line_and_section_maes_of_the_metrics(lqr_step):
    tr, n = lqr_step
    m = summarise([episode_metrics(tr, e) for e in range(tr.n_episodes)])
    shares, sections = window_shares(tr, [0, 0.5, 1.0, 1.5, 2.5, 5.0])
    assert shares.sum() == pytest.approx(m["tension_mae"]["mean"], rel=1e-12)
    np.testing.assert_allclose(sections, [m[f"tension_mae_s{i + 1}"]["mean"] for i in range(n)], rtol=1e-12)
    assert shares[0] < 0.01 * shares[1]  # before the step at 0.5 s only the noise: the windows are in time order
    whole, _ = window_shares(tr, [0, 5.0])
    assert whole[0] == pytest.approx(shares.sum(), rel=1e-12)


@pytest.mark.parametrize("edges", [[0, 1.0], [0.5, 5.0], [0, 2.0, 1.0, 5.0]])
def test_windows_that_do_not_tile_the_episode_are_refused(lqr_step, edges):
    with pytest.raises(ValueError, match="edges must increase from 0"):
        window_shares(lqr_step[0], edges)


def test_bad_window_text_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--windows", "0,a,5", "--cases", "step"])
    assert exc.value.code == 2 and "--windows '0,a,5'" in capsys.readouterr().err
