"""Report tables from fixture runs, and `r2r ablate` end to end (skip, resume, failure)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from r2r_toolkit.reporting import ablation_table, build_report, discover, over_seeds
from r2r_toolkit.reporting.tables import comparison_table, disagreements

ROOT = Path(__file__).resolve().parents[1]

# per-seed means of the fixture runs: curriculum -> seed -> (nominal tension_mae, step step_mae)
FIXTURE = {
    "three_phase": {42: (0.004, 1.2), 43: (0.006, 1.4), 44: (0.005, 1.3)},
    "vanilla": {42: (0.003, 2.0), 43: (0.005, 2.6)},
}


def write_run(root: Path, curriculum: str, seed: int, mae: float, step_mae: float) -> Path:
    run = root / f"{curriculum}_s{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(
        f"seed: {seed}\nalgo: {{total_timesteps: 1000}}\ncurriculum:\n  name: {curriculum}\n"
        "  phases: [{end: 0.4}, {end: 0.8}, {end: 1.0}]\n")
    (run / "learning_curve.csv").write_text(
        "timesteps,phase,eval_mean_reward,eval_std_reward,wall_time_s,steps_per_s\n"
        f"500,1,{-1 - seed / 100},0.1,1.0,500\n1000,3,{2 + seed / 100},0.1,2.0,500\n")
    scores = {"nominal": {"summary": {"tension_mae": {"mean": mae, "std": 0.001, "n": 10},
                                      "tension_rmse": {"mean": 1.2 * mae, "std": 0.001, "n": 10},
                                      "episode_reward": {"mean": 4.9, "std": 0.01, "n": 10}}},
              "step": {"summary": {"step_mae": {"mean": step_mae, "std": 0.1, "n": 10},
                                   "rise_time": {"mean": float("nan"), "std": float("nan"), "n": 0},
                                   "settling_time": {"mean": 0.9, "std": 0.05, "n": 10}}}}
    (run / "final_scores.json").write_text(json.dumps(scores))
    (run / "summary.json").write_text(json.dumps({"seed": seed}))
    return run


@pytest.fixture()
def fixture_runs(tmp_path):
    for cur, seeds in FIXTURE.items():
        for seed, (mae, smae) in seeds.items():
            write_run(tmp_path / "sweep", cur, seed, mae, smae)
    ev = tmp_path / "evals" / "nominal"
    ev.mkdir(parents=True)
    (ev / "metrics.json").write_text(json.dumps({"lqr": {"tension_mae": {"mean": 0.0029, "std": 0.0002},
                                                         "episode_reward": {"mean": 4.989, "std": 0.001}}}))
    (ev / "run.json").write_text(json.dumps({"case": "nominal", "paper": None}))
    return tmp_path


def test_over_seeds_is_mean_and_population_std():
    c = over_seeds([1.0, 2.0, 4.0, float("nan")])
    assert c.mean == pytest.approx(7 / 3) and c.n == 3
    assert c.std == pytest.approx(np.sqrt(((1 - 7 / 3) ** 2 + (2 - 7 / 3) ** 2 + (4 - 7 / 3) ** 2) / 3))


def test_ablation_table_aggregates_over_seeds(fixture_runs):
    train, evals = discover([fixture_runs])
    assert len(train) == 5 and len(evals) == 1
    paper = {"three_phase": {"nominal": {"tension_mae": 0.0036}, "step": {"step_mae": 0.336}}}
    t = ablation_table(train, paper)
    cur = "Curriculum (ours, 3 seeds)"
    van = "Vanilla (ours, 2 seeds)"
    assert t.columns[:2] == [cur, van]
    assert t.get("nominal:tension_mae", cur).mean == pytest.approx(0.005)
    assert t.get("nominal:tension_mae", cur).std == pytest.approx(np.std([0.004, 0.006, 0.005]))
    assert t.get("step:step_mae", van).mean == pytest.approx(2.3)
    assert t.get("step:step_mae", van).std == pytest.approx(0.3)
    assert t.get("step:rise_time", cur).n == 0  # undefined for every seed: no number invented
    assert t.get("nominal:tension_mae", "paper Curriculum").mean == 0.0036
    md = t.to_markdown()
    assert "0.005 ± 0.000816" in md and "| 0.0036 |" in md
    assert r"$\pm$" in t.to_latex()
    problems = disagreements(t, [cur], {cur: "paper Curriculum"})
    assert any("Step: Section MAE" in p and "1.3" in p for p in problems)


def test_comparison_table_and_bound_check(fixture_runs):
    train, evals = discover([fixture_runs])
    main = [r for r in train if r.curriculum == "three_phase"]
    paper = {"sac": {"tension_mae": 0.0036}, "lqr": {"tension_mae": 0.0182}}
    t = comparison_table("t2", "nominal", ["tension_mae"], main, evals, ["lqr"], paper, {"tension_mae": 0.004})
    assert t.get("tension_mae", "LQR (ours)").mean == 0.0029
    problems = disagreements(t, t.columns, {"SAC (ours, 3 seeds)": "paper SAC", "LQR (ours)": "paper LQR"})
    assert any("below the physical bound" in p and "0.0036" in p for p in problems)
    assert any("0.0029 vs the paper's 0.0182" in p for p in problems)


def test_build_report_from_fixtures(fixture_runs):
    out = fixture_runs / "report"
    index = build_report([fixture_runs], out, paper={"nominal": {"sac": {"tension_mae": 0.0036}}},
                         baselines=["lqr"], evaluate_missing=False, stats_reps=200)
    text = index.read_text()
    assert "Table 2" in text and "Table 4" in text and "paper SAC" in text
    for stem in ("table2_nominal", "table3_step", "table4_ablation"):
        for ext in ("md", "tex", "csv"):
            assert (out / "tables" / f"{stem}.{ext}").is_file()
    assert (out / "figures" / "learning_curve.png").is_file() and (out / "figures" / "learning_curve.pdf").is_file()
    import pandas as pd

    df = pd.read_csv(out / "tables" / "table4_ablation.csv")
    assert set(df.columns) == {"metric", "column", "mean", "std", "n"}


def r2r(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "r2r_cli.main", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout, env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})


QUICK = ["preset=quick", "seed=42", "algo.total_timesteps=1200", "algo.learning_starts=300", "final_eval.n_episodes=2",
         "eval.freq=600", "checkpoint.freq=600"]


@pytest.mark.slow
def test_ablate_quick_sweep_skips_and_resumes(tmp_path):
    sweep = tmp_path / "sweep"
    out = r2r("ablate", *QUICK, f"ablate_dir={sweep}")
    assert out.returncode == 0, out.stderr[-2000:]
    for cur in ("three_phase", "domain_randomization", "vanilla"):
        assert (sweep / f"{cur}_s42" / "summary.json").is_file()
    # quick-preset training is a pipeline check, and the tables say so
    assert ("Curriculum [pipeline check] (ours, 1 seed)" in out.stdout
            and "Domain Rand. [pipeline check] (ours, 1 seed)" in out.stdout)
    assert (sweep / "table4_ablation.md").is_file()
    # an interrupted run (summary missing, checkpoint present) resumes; finished ones are skipped
    (sweep / "vanilla_s42" / "summary.json").unlink()
    again = r2r("ablate", *QUICK, f"ablate_dir={sweep}")
    assert again.returncode == 0, again.stderr[-2000:]
    assert again.stdout.count("[skip]") == 2
    assert "[resume] vanilla seed 42" in again.stdout
    assert (sweep / "vanilla_s42" / "summary.json").is_file()
    report = r2r("report", f"runs=[{sweep}]", f"out={tmp_path / 'report'}", "baselines=[lqr]",
                 'baseline_overrides=["case.n_episodes=2"]')
    assert report.returncode == 0, report.stderr[-2000:]
    assert "Table 3" in (tmp_path / "report" / "index.md").read_text()


@pytest.mark.slow
def test_ablate_failed_run_does_not_sink_the_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    out = r2r("ablate", *QUICK, "curriculum=vanilla", "algo.learning_rate=0.0003,-1.0", f"ablate_dir={sweep}",
              "hydra.sweep.subdir=run${hydra.job.num}")
    # the others go on; the command then exits 1 with one line naming the failed member
    assert out.returncode == 1, out.stderr[-2000:]
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ablation=curriculum: 1 run(s) failed: vanilla seed 42"), last
    assert (sweep / "run0" / "summary.json").is_file()
    failed = json.loads((sweep / "run1" / "failed.json").read_text())
    assert "learning rate" in failed["error"].lower() or "learning_rate" in failed["error"]
    assert "[failed] vanilla seed 42" in out.stdout
    assert "failed: vanilla seed 42" in (sweep / "table4_ablation.md").read_text()


@pytest.mark.slow
def test_ablate_fast_sac_lockstep_scores_every_run(tmp_path):
    sweep = tmp_path / "fast"
    args = ["ablate", "algo=fast_sac", "preset=quick", "algo.total_timesteps=800", "algo.learning_starts=200",
            "algo.seeds=[42]", "algo.lockstep=true", "final_eval.n_episodes=2", "eval.freq=400", "checkpoint.freq=400", f"ablate_dir={sweep}"]
    out = r2r(*args)
    assert out.returncode == 0, out.stderr[-2000:]
    for cur in ("three_phase", "domain_randomization", "vanilla"):
        scores = json.loads((sweep / "fast_sac_lockstep" / f"{cur}_s42" / "final_scores.json").read_text())
        assert set(scores) == {"nominal", "step"} and "summary" in scores["step"]
    assert (out.stdout.index("Curriculum [pipeline check] (ours") < out.stdout.index("Domain Rand. [pipeline check] (ours")
            < out.stdout.index("Vanilla [pipeline check] (ours"))
    again = r2r(*args)
    assert again.returncode == 0 and "[skip] lockstep training finished" in again.stdout
    assert again.stdout.count(": scored") == 3


def test_ablation_plan_variants_seeds_and_lockstep_grouping():
    from r2r_cli.ablate_cmd import ablation_plan

    from r2r_toolkit.config import ConfigError

    p = ablation_plan(["preset=quick", "seed=42"])  # the default: the paper's Table 4, SB3 jobs
    assert p.name == "curriculum" and p.seeds == [42] and list(p.variants) == ["three_phase", "domain_randomization",
                                                                               "vanilla"]
    assert all(j.multirun and not j.fast for j in p.jobs)
    assert "hydra.sweep.subdir=vanilla_s${seed}" in p.jobs[2].overrides and "seed=42" in p.jobs[2].overrides
    fast = ablation_plan(["algo=fast_sac", "algo.seeds=[1,2]", "algo.lockstep=true"])  # curricula only: one job
    assert len(fast.jobs) == 1 and fast.jobs[0].fast and fast.seeds == [1, 2]
    assert "algo.curricula=[three_phase,domain_randomization,vanilla]" in fast.jobs[0].overrides
    alone = ablation_plan(["algo=fast_sac", "algo.seeds=[1,2]"])  # auto on a CPU: one run per process
    assert len(alone.jobs) == 6 and all(j.fast and not j.multirun for j in alone.jobs)
    assert "algo.seeds=[2]" in alone.jobs[5].overrides and "curriculum=vanilla" in alone.jobs[5].overrides
    assert any(o.endswith("/vanilla/s2") for o in alone.jobs[5].overrides if o.startswith("hydra.run.dir="))
    w = ablation_plan(["ablation=warmup", "algo=residual_sac", "algo.lockstep=true"])  # one lockstep job per variant, the base on every job
    assert [j.variant for j in w.jobs] == ["gaussian", "uniform"] and all(j.fast for j in w.jobs)
    assert "algo.warmup=uniform" in w.jobs[1].overrides and "algo=residual_sac" in w.jobs[1].overrides
    assert w.record()["variants"]["uniform"] == ["algo.warmup=uniform"]
    # a command-line setting keeps only the variants that agree with it
    assert list(ablation_plan(["curriculum=vanilla"]).variants) == ["vanilla"]
    two = ablation_plan(["curriculum=three_phase,vanilla"])  # a sweep over a variant key selects variants
    assert list(two.variants) == ["three_phase", "vanilla"]
    assert not any("curriculum=three_phase,vanilla" in o for j in two.jobs for o in j.overrides)
    assert list(ablation_plan(["ablation=residual", "only=[no_anchor]"]).variants) == ["no_anchor"]
    with pytest.raises(ConfigError, match="unknown variant 'nope'"):
        ablation_plan(["ablation=residual", "only=[nope]"])


def test_variant_table_is_mean_and_std_per_variant(fixture_runs):
    from omegaconf import OmegaConf

    from r2r_toolkit.reporting.tables import variant_table

    for cur, seeds in FIXTURE.items():  # record the variant as r2r ablate does
        for seed in seeds:
            f = fixture_runs / "sweep" / f"{cur}_s{seed}" / "config.yaml"
            cfg = OmegaConf.load(f)
            cfg.ablation_variant = "ref" if cur == "three_phase" else "other"
            f.write_text(OmegaConf.to_yaml(cfg))
    train, _ = discover([fixture_runs])
    info = {"ablation": "demo", "description": "d", "base": ["algo=residual_sac"],
            "variants": {"ref": [], "other": ["curriculum=vanilla"], "missing": ["algo.warmup=uniform"]}}
    t = variant_table(train, info)
    assert t.columns == ["ref (3 seeds)", "other (2 seeds)", "missing (0 seeds)"]
    assert t.get("nominal:tension_mae", "ref (3 seeds)").mean == pytest.approx(0.005)
    assert t.get("step:step_mae", "other (2 seeds)").std == pytest.approx(0.3)
    assert any("no scored run yet" in n for n in t.notes) and any("algo=residual_sac" in n for n in t.notes)
