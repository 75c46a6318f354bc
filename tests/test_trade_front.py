"""tools/trade_front.py: the front is the non-dominated set, the corner is the one both items ask for,
and the tuned LQR's row is the harness's own numbers."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from trade_front import in_corner, main, pareto_front  # noqa: E402


def _row(reward: float, line: float) -> dict:
    return {"nominal_reward": reward, "line_mae": line}


def test_the_front_keeps_exactly_the_points_no_other_beats_on_both():
    rows = [_row(4.0, 1.0), _row(5.0, 2.0), _row(3.0, 0.5), _row(3.5, 1.5), _row(5.0, 2.5), _row(4.0, 1.0)]
    # (3.5, 1.5) is beaten by (4.0, 1.0); (5.0, 2.5) by (5.0, 2.0); equal points do not beat each other
    assert pareto_front(rows) == [2, 0, 5, 1]


def test_the_corner_needs_both_at_least_as_good_and_one_strictly():
    ref = _row(4.98867, 0.64597)
    assert in_corner(_row(4.98870, 0.64590), ref)
    assert in_corner(_row(4.98867, 0.64590), ref)
    assert in_corner(_row(4.98870, 0.64597), ref)
    assert not in_corner(_row(4.98867, 0.64597), ref)  # the reference itself
    assert not in_corner(_row(4.98880, 0.64629), ref)  # the reward's optimum, a higher line MAE
    assert not in_corner(_row(4.96268, 0.64588), ref)  # a lower line MAE, a lower reward


@pytest.mark.slow
def test_the_tuned_row_is_the_harness_lqr_and_every_point_lands_in_the_csv(tmp_path, capsys):
    from plan_track import scores, tuned_lqr

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    out = tmp_path / "points.csv"
    main(["--cases", "mismatch_ea_high", "--q-tension", "5000", "--q-velocity", "1", "--r", "0.05",
          "--ema", "false", "--reward-velocity", "64", "--jobs", "1", "--csv", str(out)])
    printed = capsys.readouterr().out
    rows = list(csv.DictReader(out.open()))
    assert [r["family"] for r in rows] == ["tuned", "lqr", "lqr_reward_v", "named"]
    assert {r["case"] for r in rows} == {"mismatch_ea_high"}
    for case, col in (("nominal", "nominal_reward"), ("mismatch_ea_high", "line_mae")):
        cfg = compose("eval", [f"case={case}"])
        e, reward = scores(cfg, {"lqr": tuned_lqr(cfg, plant_from_cfg(cfg.plant), task_from_cfg(cfg.task))})["lqr"]
        want = reward if col == "nominal_reward" else e.mean()
        assert float(rows[0][col]) == pytest.approx(want, rel=1e-12)
    tuned = {k: float(rows[0][k]) for k in ("nominal_reward", "line_mae")}
    for r in rows[1:]:
        point = {k: float(r[k]) for k in ("nominal_reward", "line_mae")}
        assert (r["corner"] == "True") == in_corner(point, tuned)
    assert "linear designs in the corner on all 1 case(s)" in printed
    png = tmp_path / "front.png"
    main(["--replot", str(out), "--figure", str(png)])  # redrawn from the CSV alone
    assert png.stat().st_size > 10_000 and not list(tmp_path.glob("*.tmp*"))


@pytest.mark.parametrize("args, message", [
    (["--cases", "nominal"], "'nominal' must be a conf/case other than nominal"),
    (["--cases", "step,no_such_case"], "'no_such_case' must be a conf/case other than nominal"),
    (["--reward-velocity", "0"], "--reward-velocity='0'"),
    (["--r", "0.1,x"], "--r='0.1,x': must be comma-separated positive numbers"),
    (["--q-tension", "-5"], "--q-tension='-5'"),
    (["--jobs", "0"], "--jobs=0: must be an integer >= 1"),
    (["--replot", "x.csv"], "--replot needs --figure"),
    (["--replot", "/nonexistent/x.csv", "--figure", "f.png"], "--replot /nonexistent/x.csv: no such file"),
])
def test_bad_options_are_one_line_errors(args, message):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_run_folder_without_final_scores_fails_before_any_scoring(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["--runs", str(tmp_path)])
    assert "no final_scores.json" in str(exc.value)
