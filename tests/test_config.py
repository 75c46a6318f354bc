"""Hydra configs: every group composes and validates; bad values fail with one line."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from r2r_toolkit.config import ConfigError, compose, group_options, plant_from_cfg, task_from_cfg, validate
from r2r_toolkit.envs import build_line_task

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("plant", group_options("plant"))
@pytest.mark.parametrize("task", group_options("task"))
def test_every_plant_and_task_composes_and_builds(plant, task):
    cfg = compose("inspect_plant", [f"plant={plant}", f"task={task}"])
    validate(cfg)
    line = build_line_task(plant=plant_from_cfg(cfg.plant), task=task_from_cfg(cfg.task))
    assert line.n == cfg.plant.n_sections


def test_paper_defaults():
    cfg = compose("inspect_plant")
    p = plant_from_cfg(cfg.plant)
    assert (p.n_sections, p.EA, p.dt) == (3, pytest.approx(2400.0), 0.01)
    t = task_from_cfg(cfg.task)
    assert (t.u_scale, t.ema_beta, t.noise_std, t.max_steps) == (2.0, 0.7, 0.05, 500)
    assert t.reward.w_T == 100 and t.reward.w_v == 1000 and t.reward.scale == 0.01


@pytest.mark.parametrize("algo", [a for a in group_options("algo")])
def test_the_quick_preset_composes_with_every_learner(algo):
    """preset=quick is a pipeline check for every learner: its common part and the learner's own
    small budget (conf/preset_algo/quick_<algo>.yaml) compose, and the budget is smaller."""
    from r2r_toolkit.training.learners import learner_for

    full, quick = compose("train", [f"algo={algo}"]), compose("train", [f"algo={algo}", "preset=quick"])
    assert quick.preset_label == "quick" and quick.final_eval.n_episodes == 3
    budget = "max_iterations" if "max_iterations" in full.algo else "total_timesteps"
    assert quick.algo[budget] < full.algo[budget]
    learner_for(quick.algo).validate(quick)


def test_the_default_learner_is_apg_and_the_ablations_the_papers_sac():
    assert compose("train", []).algo.label == "apg"
    assert compose("ablate", []).algo.name == "sac"


@pytest.mark.parametrize(
    "override, field",
    [("plant.n_sections=0", "plant.n_sections"), ("plant.L=-1", "plant.L"), ("plant.J=0", "plant.J"),
     ("plant.dt=0", "plant.dt"), ("plant.E=1000", "plant.E"), ("task.ema_beta=1.5", "task.ema_beta"),
     ("task.action_mode=torque", "task.action_mode"), ("plant.L=[1,2]", "plant.L")],
)
def test_bad_values_fail_with_the_field_named(override, field):
    cfg = compose("inspect_plant", [override])
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg


def test_type_errors_fail_at_compose():
    with pytest.raises(Exception, match="n_sections"):
        compose("inspect_plant", ["plant.n_sections=abc"])


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "r2r_cli.main", *args], capture_output=True, text=True, cwd=ROOT)


def test_cli_plant_prints_equilibrium_and_verdict():
    out = run_cli("plant")
    assert out.returncode == 0, out.stderr
    assert "2.53165, 2.53165, 3.73165" in out.stdout
    assert "CANNOT hold" in out.stdout
    assert "rank           6 of 6" in out.stdout


@pytest.mark.parametrize(
    "args, needle",
    [(["plant=foo"], "plant=foo: unknown choice; valid: "), (["plant.n_sections=0"], "plant.n_sections=0"),
     (["plant.L=-1"], "plant.L=-1"), (["plant.nope=1"], "plant.nope")],
)
def test_cli_bad_input_is_one_line_exit_2(args, needle):
    out = run_cli("plant", *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in out.stderr


def test_cli_help_on_every_command():
    import typer
    from r2r_cli.main import app

    out = run_cli("--help")
    assert out.returncode == 0
    commands = sorted(typer.main.get_command(app).commands)
    assert "plant" in commands
    for cmd in commands:
        sub = run_cli(cmd, "--help")
        assert sub.returncode == 0 and "Usage" in sub.stdout, cmd


@pytest.mark.slow
def test_wheel_ships_configs_and_cli(tmp_path):
    """A non-editable install finds its Hydra configs (conf/ installs as r2r_conf)."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True)
    wheel = next(tmp_path.glob("r2r_toolkit-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "r2r_conf/plant/three_section.yaml" in names
    assert "r2r_cli/main.py" in names
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    code = (f"import r2r_conf, r2r_toolkit.config as c; assert str(c.config_dir()).startswith({str(target)!r}); "
            "print(c.compose('inspect_plant', ['plant=six_section']).plant.n_sections)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(target), "PATH": ""})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "6"
