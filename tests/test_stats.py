"""Multi-seed statistics (rliable): IQM, intervals, the table, and their place in the report and ablate."""

import json
from pathlib import Path

import numpy as np
import pytest

from r2r_toolkit.reporting.stats import (
    STAT_COLUMNS,
    interval_estimates,
    save_stats,
    stats_markdown,
    stats_table,
)

REPS = 300  # enough for the checks below; the commands use 2000

# per-seed scores of the fake runs: curriculum -> seed -> (nominal tension_mae [N], nominal episode_reward)
FAKE = {"three_phase": {42: (0.004, 4.90), 43: (0.006, 4.80), 44: (0.005, 4.95)},
        "vanilla": {42: (0.003, 4.70), 43: (0.009, 4.60)}}
LQR = {"tension_mae": 0.0029, "episode_reward": 4.989}


def write_run(root: Path, curriculum: str, seed: int, metrics: dict, variant=None, episodes: Path = None) -> Path:
    """A finished, scored training run as ``r2r train`` leaves it: config, curve, and per case the
    harness's ``final_eval/<case>/metrics.json`` (and ``config.yaml`` of its episodes, if given)."""
    run = root / f"{curriculum}_s{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(
        f"seed: {seed}\nalgo: {{total_timesteps: 1000}}\ncurriculum:\n  name: {curriculum}\n"
        "  phases: [{end: 0.4}, {end: 0.8}, {end: 1.0}]\n"
        + (f"ablation_variant: {variant}\n" if variant else ""))
    (run / "learning_curve.csv").write_text(
        "timesteps,phase,eval_mean_reward,eval_std_reward,wall_time_s,steps_per_s\n500,1,1.0,0.1,1.0,500\n"
        "1000,3,2.0,0.1,2.0,500\n")
    scores = {}
    for case, per_metric in metrics.items():
        summ = {m: {"mean": v, "std": 0.0} for m, v in per_metric.items()}
        fe = run / "final_eval" / case
        fe.mkdir(parents=True)
        (fe / "metrics.json").write_text(json.dumps({"sac": summ}))
        if episodes is not None:
            (fe / "config.yaml").write_text(episodes.read_text())
        scores[case] = {"summary": {m: {**s, "n": 3} for m, s in summ.items()}}
    (run / "final_scores.json").write_text(json.dumps(scores))
    (run / "summary.json").write_text(json.dumps({"seed": seed}))
    return run


def write_eval(folder: Path, case: str, metrics: dict) -> Path:
    """An ``r2r eval`` folder (metrics.json, run.json)."""
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(
        {c: {m: {"mean": v, "std": 0.0} for m, v in ms.items()} for c, ms in metrics.items()}))
    (folder / "run.json").write_text(json.dumps({"case": case, "paper": None}))
    return folder


@pytest.fixture()
def fake_runs(tmp_path):
    for cur, seeds in FAKE.items():
        for seed, (mae, rew) in seeds.items():
            write_run(tmp_path / "sweep", cur, seed, {"nominal": {"tension_mae": mae, "episode_reward": rew}})
    write_eval(tmp_path / "evals" / "nominal", "nominal", {"lqr": LQR})
    return tmp_path


def test_iqm_and_mean_against_hand_computation():
    x = np.arange(100.0)
    x[99] = 1e4  # one outlier: the IQM (mean of the middle 50) ignores it, the mean does not
    est = interval_estimates(x, reps=REPS)
    assert est["n_seeds"] == 100
    assert est["iqm"] == pytest.approx(np.mean(np.arange(25, 75)))  # 49.5
    assert est["mean"] == pytest.approx((4950 - 99 + 1e4) / 100)
    plain = interval_estimates(np.arange(100.0), reps=2000)
    assert plain["iqm"] == pytest.approx(49.5) and plain["mean"] == pytest.approx(49.5)
    # the mean's 95 % bootstrap interval is close to the normal one, 49.5 -+ 1.96 sd / sqrt(n)
    half = 1.96 * np.std(np.arange(100.0)) / 10
    assert plain["mean_lo"] == pytest.approx(49.5 - half, abs=1.0)
    assert plain["mean_hi"] == pytest.approx(49.5 + half, abs=1.0)
    # 8 seeds: 2 trimmed at each end; 3 seeds: nothing trimmed, IQM = mean
    assert interval_estimates([0, 1, 2, 3, 4, 5, 6, 100], reps=50)["iqm"] == pytest.approx(3.5)
    assert interval_estimates([1.0, 2.0, 4.0], reps=50)["iqm"] == pytest.approx(7 / 3)
    one = interval_estimates([0.5])
    assert one["iqm"] == 0.5 and np.isnan(one["iqm_lo"]) and np.isnan(one["mean_hi"])


def test_intervals_are_deterministic_contain_the_estimate_and_leave_numpy_alone():
    x = np.random.default_rng(7).lognormal(size=9)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = interval_estimates(x, reps=REPS)
    b = interval_estimates(x, reps=REPS)
    assert a == b
    assert np.array_equal(np.random.get_state()[1], before)  # the global generator is restored
    assert a["iqm_lo"] <= a["iqm"] <= a["iqm_hi"] and a["mean_lo"] <= a["mean"] <= a["mean_hi"]
    assert a["iqm_lo"] < a["iqm_hi"]
    with pytest.raises(ValueError, match="finite"):
        interval_estimates([1.0, float("nan")])


def test_table_round_trips_through_pandas(tmp_path):
    import pandas as pd

    scores = {"A": {"nominal": {"tension_mae": [0.004, 0.006, 0.005], "episode_reward": [4.9, 4.8, 4.95]}},
              "B": {"nominal": {"tension_mae": [0.003, None], "episode_reward": [4.7, 4.6]}}}
    base = {"lqr": {"nominal": LQR}, "pi": {"nominal": {"tension_mae": 0.0048}}}
    t = stats_table(scores, base, reps=REPS)
    assert list(t.columns) == STAT_COLUMNS + ["lqr", "pi"]
    assert stats_table(scores, base, reps=REPS).equals(t)  # same input, same numbers
    csv, md = save_stats(t, tmp_path, "s")
    back = pd.read_csv(csv)
    assert list(back.columns) == list(t.columns) and len(back) == 4
    row = back[(back.variant == "A") & (back.metric == "tension_mae")].iloc[0]
    assert row.iqm == pytest.approx(0.005) and row.n_seeds == 3 and row.better == "lower" and row.unit == "N"
    assert row.lqr == pytest.approx(0.0029) and row.pi == pytest.approx(0.0048)
    b = back[(back.variant == "B") & (back.metric == "tension_mae")].iloc[0]
    assert b.n_seeds == 1 and b.n_undefined == 1 and np.isnan(b.iqm_lo)  # one seed: no interval
    assert np.isnan(back[(back.variant == "B") & (back.metric == "episode_reward")].iloc[0].pi)
    text = md.read_text()
    assert "| A | nominal | Tension MAE (N) ↓ | 3 | 0.005 [" in text and "| 0.0029 | 0.0048 |" in text
    assert "Mean episode reward ↑" in text
    assert stats_markdown(back) == stats_markdown(t)  # the CSV renders as the table did


def test_report_renders_the_stats_from_fake_runs(fake_runs):
    import pandas as pd

    from r2r_toolkit.reporting import build_report

    out = fake_runs / "report"
    index = build_report([fake_runs], out, baselines=["lqr"], evaluate_missing=False, stats_baselines=["lqr"],
                         stats_reps=REPS)
    text = index.read_text()
    assert "## Multi-seed statistics" in text and "![](figures/performance_profile.png)" in text
    df = pd.read_csv(out / "tables" / "seed_stats.csv")
    cur = df[(df.variant == "Curriculum") & (df.metric == "tension_mae")].iloc[0]
    assert cur.n_seeds == 3 and cur.iqm == pytest.approx(0.005) and cur.iqm_lo <= 0.005 <= cur.iqm_hi
    van = df[(df.variant == "Vanilla") & (df.metric == "episode_reward")].iloc[0]
    assert van.n_seeds == 2 and van["mean"] == pytest.approx(4.65) and van.lqr == pytest.approx(4.989)
    assert "| Curriculum | nominal | Tension MAE (N) ↓ | 3 | 0.005 [" in text
    assert (out / "tables" / "seed_stats.md").read_text().count("| Vanilla |") == 2
    for ext in ("png", "pdf"):
        assert (out / "figures" / f"performance_profile.{ext}").stat().st_size > 0


def test_ablate_summary_shows_iqm_beside_the_baselines(fake_runs, capsys):
    from r2r_cli.ablate_cmd import summarise_variants

    folder = fake_runs / "ablate"
    for cur, seeds in FAKE.items():
        for seed, (mae, rew) in seeds.items():
            write_run(folder, cur, seed, {"nominal": {"tension_mae": mae, "episode_reward": rew}},
                      variant="ref" if cur == "three_phase" else "other")
    write_eval(folder / "evals" / "nominal", "nominal", {"lqr": LQR, "mpc": {"tension_mae": 0.0030}})
    (folder / "ablation.json").write_text(json.dumps(
        {"ablation": "demo", "description": "d", "seeds": [42, 43, 44], "base": [],
         "variants": {"ref": [], "other": ["curriculum=vanilla"]}}))
    md = summarise_variants(folder)
    assert "IQM [95 % CI]" in md and "| LQR | MPC |" in md
    assert "| ref | nominal | Tension MAE (N) ↓ | 3 | 0.005 [" in md and "| 0.0029 | 0.003 |" in md
    assert "the same episodes are assumed, not checked" in md  # these fake runs record no episode set
    assert (folder / "stats_demo.csv").is_file() and (folder / "performance_profile_demo.png").is_file()
    assert "performance_profile_demo.png" in (folder / "stats_demo.md").read_text()


def test_baselines_scored_by_the_harness_on_the_runs_episodes(tmp_path, monkeypatch):
    """Runs that record their episodes get the baselines of those very episodes, scored once."""
    from omegaconf import OmegaConf

    from r2r_toolkit.config import compose
    from r2r_toolkit.reporting import discover, stats
    from r2r_toolkit.reporting.runs import read_metrics

    cfg = compose("eval", ["case=nominal", "case.n_episodes=1"])
    episodes = tmp_path / "episodes.yaml"
    episodes.write_text(OmegaConf.to_yaml(OmegaConf.create(
        {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("plant", "task", "case")}), resolve=True))
    for seed in (42, 43):
        write_run(tmp_path / "runs", "three_phase", seed, {"nominal": {"tension_mae": 0.004 + seed / 1e4}},
                  episodes=episodes)
    train, _ = discover([tmp_path / "runs"])
    groups = stats.group_runs(train)
    assert list(groups) == ["Curriculum"] and [r.seed for r in groups["Curriculum"]] == [42, 43]
    vb, notes = stats.group_baselines(groups, ["lqr"], tmp_path / "baselines")
    key = stats.episode_key(episodes)
    written = read_metrics(tmp_path / "baselines" / f"nominal_{key[:10]}" / "metrics.json")
    assert vb["Curriculum"]["lqr"]["nominal"]["tension_mae"] == written["lqr"]["tension_mae"]["mean"] > 0
    assert notes == []

    def no_harness(*a, **k):
        raise AssertionError("scored again")

    monkeypatch.setattr(stats, "score_baselines", no_harness)
    again, _ = stats.group_baselines(groups, ["lqr"], tmp_path / "baselines")  # the folder is reused
    assert again == vb
