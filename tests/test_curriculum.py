"""Curricula as data: the paper's phases, progress-based switching, one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from r2r_toolkit.config import ConfigError, compose
from r2r_toolkit.task import ReferenceDistribution
from r2r_toolkit.training.curriculum import Curriculum, CurriculumError, Phase, curriculum_from_cfg
from r2r_toolkit.training.sac import curriculum_of, validate_train

BOUNDS = (10.0, 50.0)


def test_three_phase_is_the_papers():
    cur = curriculum_of(compose("train", ["curriculum=three_phase"]))
    assert [p.end for p in cur.phases] == [0.4, 0.8, 1.0]
    refs = [p.reference for p in cur.phases]
    assert [r.tension_range for r in refs] == [(27.0, 33.0), (25.0, 35.0), (20.0, 40.0)]
    assert [r.velocity_range for r in refs] == [(0.0095, 0.0105), (0.009, 0.011), (0.008, 0.012)]
    assert [r.step_probability for r in refs] == [0.1, 0.2, 0.3]
    assert all(isinstance(r, ReferenceDistribution) for r in refs)
    assert cur.boundaries(500_000) == [200_000, 400_000]  # the paper's 200k / 400k
    assert cur.boundaries(100_000) == [40_000, 80_000]


@pytest.mark.parametrize("p,phase", [(0.0, 0), (0.3999, 0), (0.4, 1), (0.7999, 1), (0.8, 2), (1.0, 2)])
def test_phase_by_progress(p, phase):
    cur = curriculum_of(compose("train", []))
    assert cur.phase_index(p) == phase


def test_single_phase_curricula():
    dr = curriculum_of(compose("train", ["curriculum=domain_randomization"]))
    va = curriculum_of(compose("train", ["curriculum=vanilla"]))
    assert len(dr.phases) == len(va.phases) == 1
    assert dr.phases[0].reference.tension_range == (20.0, 40.0)
    assert va.phases[0].reference.tension_range == (27.0, 33.0)
    assert sum(va.phases[0].reference.tension_range) / 2 == 30.0


def _cur(*phases):
    return Curriculum("x", tuple(Phase(end, ReferenceDistribution(tension_range=tr)) for end, tr in phases))


@pytest.mark.parametrize("phases,needle", [
    (((0.5, (27, 33)), (0.5, (25, 35)), (1.0, (20, 40))), "phases[1].end=0.5"),
    (((0.4, (27, 33)), (0.9, (25, 35))), "phases[1].end=0.9"),
    (((0.4, (33, 27)), (1.0, (25, 35))), "phases[0].tension_range=[33, 27]"),
    (((1.0, (5, 40)),), "phases[0].tension_range=[5, 40]"),
    (((1.0, (20, 60)),), "outside the tension bounds"),
    ((), "phases=[]"),
])
def test_bad_curricula_refused(phases, needle):
    with pytest.raises(CurriculumError, match=None) as err:
        _cur(*phases).validate(BOUNDS)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg


def test_any_phase_list_from_config():
    cfg = compose("train", ["curriculum.phases=[{end:0.5,tension_range:[28,32]},{end:1.0,tension_range:[22,38],"
                            "step_probability:0.5}]"])
    cur = curriculum_from_cfg(cfg.curriculum, BOUNDS)
    assert [p.end for p in cur.phases] == [0.5, 1.0]
    assert cur.phases[1].reference.step_probability == 0.5
    assert cur.phases[0].reference.velocity_range == (0.0095, 0.0105)  # schema default


def test_validate_train_names_field():
    with pytest.raises(ConfigError, match=r"algo.gamma=1.5"):
        validate_train(compose("train", ["algo=sac", "algo.gamma=1.5"]))
    with pytest.raises(ConfigError, match=r"curriculum.phases\[2\].end=0.9"):
        validate_train(compose("train", ["algo=sac", "curriculum.phases.2.end=0.9"]))


def test_cli_bad_curriculum_exits_2():
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", "curriculum.phases.1.tension_range=[35,25]"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "curriculum.phases[1].tension_range=[35.0, 25.0]" in lines[0], res.stderr


def test_cli_unknown_algo_key_exits_2():
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", "algo.total_timestep=10"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "total_timestep" in res.stderr and len(res.stderr.strip().splitlines()) == 1
