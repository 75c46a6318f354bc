"""``r2r eval`` end to end: files, keys, compare form, multirun, one-line errors with exit 2."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

BASE = ["case.n_episodes=2", "task.max_steps=80", "figures=false"]
POOLED = {"tension_mae", "tension_rmse", "velocity_mae", "velocity_rmse", "episode_reward", "control_smoothness"}
STEP = {"step_mae", "step_rmse", "rise_time", "settling_time", "overshoot_pct", "adjacent_max_deviation",
        "adjacent_settling_time"}


def r2r(*args, cwd=None):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("R2R_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "r2r_cli.main", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_eval_nominal_lqr_writes_results(tmp_path):
    out = tmp_path / "run"
    res = r2r("eval", "case=nominal", "controller=lqr", f"hydra.run.dir={out}", "case.n_episodes=2",
              "task.max_steps=60")
    assert res.returncode == 0, res.stderr
    assert "tension_mae" in res.stdout and "paper LQR" in res.stdout and str(out) in res.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"lqr"}
    assert POOLED <= set(metrics["lqr"])
    assert set(metrics["lqr"]["tension_mae"]) == {"mean", "std"}
    df = pd.read_csv(out / "episodes.csv")
    assert len(df) == 2 and set(df["controller"]) == {"lqr"}
    assert {"tension.png", "velocity.png", "tracking_error.png", "control.png"} <= {
        p.name for p in (out / "figures").iterdir()}
    import numpy as np

    z = np.load(out / "trajectories.npz")
    assert z["lqr__T"].shape == (2, 61, 3)


def test_compare_step_case_on_six_sections(tmp_path):
    out = tmp_path / "cmp"
    res = r2r("eval", "case=step", "plant=six_section", "controllers=[lqr,pi,feedforward]",
              f"hydra.run.dir={out}", *BASE)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"lqr", "pi", "feedforward"}
    assert (POOLED | STEP) <= set(metrics["pi"])
    assert "tension_mae_s6" in metrics["lqr"]


def test_multirun_over_controllers(tmp_path):
    res = r2r("eval", "controller=lqr,feedforward", "-m", f"hydra.sweep.dir={tmp_path}", *BASE)
    assert res.returncode == 0, res.stderr
    found = sorted(p.parent.name for p in tmp_path.rglob("metrics.json"))
    assert len(found) == 2 and any("feedforward" in f for f in found)


@pytest.mark.parametrize("args, needle", [
    (["controller=nope"], "controller=nope"),
    (["case=nope"], "case=nope"),
    (["controllers=[lqr,nope]"], "nope"),
    (["controller=lqr", "controller.r=-1"], "controller"),
    (["case.n_episodes=0"], "n_episodes"),
])
def test_bad_choices_exit_2_with_one_line(tmp_path, args, needle):
    res = r2r("eval", *BASE, *args, f"hydra.run.dir={tmp_path}")
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], res.stderr


def test_unknown_controller_lists_valid_ones(tmp_path):
    res = r2r("eval", "controller=nope", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 2 and "lqr" in res.stderr and "mpc" in res.stderr


def test_missing_checkpoint_is_one_line(tmp_path):
    from r2r_toolkit.config import group_options

    if "sac" not in group_options("controller"):
        pytest.skip("no learned-policy controller config in conf/controller")
    res = r2r("eval", *BASE, "controller=sac", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 2 and "checkpoint" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
