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
    res = r2r("eval", "case=nominal", "controller=lqr", f"hydra.run.dir={out}", "case.n_episodes=2")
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
    assert z["lqr__T"].shape == (2, 501, 3)
    short = r2r("eval", "case=nominal", "controller=lqr", f"hydra.run.dir={out}_short", "case.n_episodes=1",
                "task.max_steps=60", "figures=false")
    assert "no paper columns: task differs" in short.stdout and "paper LQR" not in short.stdout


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
    res = r2r("eval", *BASE, "controller=sac", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 2 and "checkpoint" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("case", ["nominal", "step"])
def test_fast_and_cvxpy_mpc_report_equal_metrics(tmp_path, case):
    out = tmp_path / case
    res = r2r("eval", f"case={case}", "controllers=[mpc,mpc_cvxpy]", f"hydra.run.dir={out}",
              "case.n_episodes=1", "task.max_steps=120", "figures=false")
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key, val in m["mpc"].items():
        ref = m["mpc_cvxpy"][key]["mean"]
        if ref is None:  # NaN (e.g. no settling time on a short episode) is written as null
            assert val["mean"] is None, key
        else:
            assert val["mean"] == pytest.approx(ref, rel=1e-5, abs=1e-9), key
    run = json.loads((out / "run.json").read_text())
    assert run["controllers"]["mpc"]["stats"]["solve_time_median_s"] > 0


SIX = ["plant=six_section", "case=step", "case.reference.tension=[28,36,20,40,24,32]",
       "case.reference.steps=[{time:0.5,section:3,value:44.0}]", "case.stepped_section=3"]


def test_custom_six_section_case_has_per_section_metrics(tmp_path):
    out = tmp_path / "six"
    res = r2r("eval", *SIX, "controllers=[lqr,mpc]", f"hydra.run.dir={out}", "case.n_episodes=1",
              "task.max_steps=150", "figures=false", "case.metrics.settling_band=final")
    assert res.returncode == 0, res.stderr
    assert "paper" not in res.stdout.split("\n")[1]  # the modified case shows no paper columns
    assert "no paper columns" in res.stdout and "per section" in res.stdout
    m = json.loads((out / "metrics.json").read_text())
    for i in range(1, 7):
        for key in ("settling_time", "steady_state_error", "min_tension", "max_tension"):
            assert f"{key}_s{i}" in m["mpc"], (key, i)
    assert m["lqr"]["max_tension_s3"]["mean"] > 40.0  # section 3 on its way from 20 N to 44 N
    sections = pd.read_csv(out / "sections.csv")
    assert len(sections) == 12 and set(sections["section"]) == set(range(1, 7))


def test_design_point_changes_the_six_section_result(tmp_path):
    got = {}
    for dp in ("reference", "nominal"):
        out = tmp_path / dp
        res = r2r("eval", *SIX, "controller=lqr", f"controller.design_point={dp}", f"hydra.run.dir={out}",
                  "case.n_episodes=1", "task.max_steps=100", "figures=false")
        assert res.returncode == 0, res.stderr
        got[dp] = json.loads((out / "metrics.json").read_text())["lqr"]["tension_mae"]["mean"]
    assert got["reference"] != got["nominal"]


def test_plant_takes_per_span_tensions_and_refuses_a_wrong_length():
    res = r2r("plant", "plant=six_section", "tension=[28,36,20,40,24,32]")
    assert res.returncode == 0, res.stderr
    assert "[28, 36, 20, 40, 24, 32]" in res.stdout
    bad = r2r("plant", "plant=six_section", "tension=[28,36]")
    assert bad.returncode == 2 and bad.stderr.strip() == (
        "error: tension=[28.0, 36.0]: expected a scalar or 6 values (one per span)")
    ref = r2r("eval", "plant=six_section", "case.reference.tension=[28,36]")
    assert ref.returncode == 2 and "np.float64" not in ref.stderr and "[28.0, 36.0]" in ref.stderr


def test_eval_help_shows_the_whole_example():
    res = r2r("eval", "--help")
    assert res.returncode == 0 and "controllers=[lqr,mpc,pi,feedforward]" in res.stdout


def test_mismatch_and_disturbance_cases_score_every_controller(tmp_path):
    for case in ("mismatch_fb_high", "load_disturbance"):
        out = tmp_path / case
        res = r2r("eval", f"case={case}", "controllers=[lqr,mpc,feedforward]", f"hydra.run.dir={out}",
                  "case.n_episodes=1", "task.max_steps=200", "figures=false")
        assert res.returncode == 0, res.stderr
        m = json.loads((out / "metrics.json").read_text())
        # the feed-forward is the design line's: on the other line it leaves an error a feedback removes
        assert m["feedforward"]["tension_mae"]["mean"] > m["lqr"]["tension_mae"]["mean"], case
        if case == "load_disturbance":
            assert m["feedforward"]["steady_state_error_s2"]["mean"] > 10 * m["lqr"]["steady_state_error_s2"]["mean"]


@pytest.mark.parametrize("args, needle", [
    (["case=mismatch_j_low", "case.line.scale.J=-1"], "case.line.scale.J=[-1.0]"),
    (["case=mismatch_j_low", "case.line.scale.E=[1,2,3]"], "case.line.scale.E"),
    (["case=nominal", "+case.line.scale.T_in=2"], "case.line.scale.T_in"),
    (["case=load_disturbance", "case.disturbance.0.roller=9"], "case.disturbance.0.roller=9"),
    (["case=load_disturbance", "case.disturbance.0.torque=nan"], "case.disturbance.0.torque=nan"),
    (["case=step", "case.metrics.settling_band=both"], "case.metrics.settling_band='both'"),
    (["case=step", "case.metrics.steady_state_fraction=0"], "case.metrics.steady_state_fraction=0.0"),
    (["controller=mpc", "controller.design_point=somewhere"], "controller.design_point='somewhere'"),
])
def test_bad_case_line_and_metric_options_exit_2(tmp_path, args, needle):
    res = r2r("eval", *BASE, *args, f"hydra.run.dir={tmp_path}")
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], res.stderr
