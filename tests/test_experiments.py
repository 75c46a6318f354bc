"""Experiment manifests (conf/experiment/) and ``r2r reproduce``: schema, skipping, rendering, CLI.

No real training or evaluation runs here: commands are fake (a runner that records them, or a
``python -c`` one-liner) and result folders are written by the tests.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from cli_runner import run_cli

from r2r_toolkit.errors import ConfigError
from r2r_toolkit.reporting.experiment_tables import render_section
from r2r_toolkit.reporting.experiments import (
    RECORD,
    load_all,
    load_experiment,
    parse_experiment,
    plan,
    read_record,
    reproduce,
    subprocess_runner,
)


def manifest(**changes) -> dict:
    """A valid manifest: two evals read by a metrics table and an across_runs table."""
    d = {"title": "Demo", "description": "Two evals.",
         "runs": [{"name": "nominal", "command": 'r2r eval case=nominal "controllers=[lqr,pi]" figures=false'},
                  {"name": "step", "command": "r2r eval case=step controller=lqr figures=false", "label": "the step"}],
         "tables": [{"kind": "metrics", "runs": ["nominal"], "metrics": ["tension_mae", "episode_reward"]},
                    {"kind": "across_runs", "runs": ["nominal", "step"], "metrics": ["tension_mae"],
                     "controllers": ["lqr"]}]}
    d.update(changes)
    return d


def write_eval(folder: Path, case: str, metrics: dict, paper: dict | None = None) -> None:
    """A fake ``r2r eval`` folder: metrics.json and run.json."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "metrics.json").write_text(json.dumps(metrics))
    (folder / "run.json").write_text(json.dumps({"case": case, "paper": paper}))




# --------------------------------------------------------------------------- schema


def test_shipped_manifests_load_and_expand_seeds():
    exps = {e.name: e for e in load_all()}
    assert {"baselines", "bounds", "zoo_policy", "mpc_solve_time", "mpc_preview", "design_point", "mismatch",
            "residual_sac_fresh_seeds"} <= set(exps)
    fresh = exps["residual_sac_fresh_seeds"]
    assert fresh.seeds and {f"s{s}" for s in fresh.seeds} <= {r.name for r in fresh.runs}
    s = fresh.run(f"s{fresh.seeds[0]}")
    assert f"seed={fresh.seeds[0]}" in s.command and s.done == (f"three_phase_s{fresh.seeds[0]}/final_scores.json",)
    assert fresh.tables[0].runs == tuple(f"s{x}" for x in fresh.seeds)
    assert exps["baselines"].run("nominal").done == ("metrics.json", "run.json")  # eval's default marker


@pytest.mark.parametrize("change, field", [
    ({"tables": [{"kind": "histogram", "runs": ["nominal"]}]}, "tables[0].kind"),
    ({"runs": [{"name": "a", "comand": "r2r eval"}]}, "runs[0].comand"),
    ({"runs": [{"name": "a", "command": "bash -c true"}]}, "runs[0].command"),
    ({"runs": [{"name": "a", "command": "r2r eval hydra.run.dir=x"}]}, "runs[0].command"),
    ({"runs": [{"name": "a", "command": "r2r ablate ablate_dir={run_dir}"}]}, "runs[0].done"),
    ({"runs": [{"name": "a", "command": 'r2r eval "unbalanced'}]}, "runs[0].command"),
    ({"runs": [{"name": "../up", "command": "r2r eval"}]}, "runs[0].name"),
    ({"runs": [{"name": "s{seed}", "command": "r2r train seed={seed}"}]}, "runs[0].name"),
    ({"seeds": [1, "two"]}, "seeds"),
    ({"tables": [{"kind": "metrics", "runs": ["nowhere"]}]}, "tables[0].runs"),
    ({"tables": [{"kind": "metrics", "runs": ["nominal", "step"]}]}, "tables[0].runs"),
    ({"tables": [{"kind": "bounds", "runs": ["nominal"]}]}, "tables[0].runs"),
    ({"tables": [{"kind": "metrics", "runs": ["nominal"], "speed": "yes"}]}, "tables[0].speed"),
    ({"tables": [{"kind": "across_runs", "runs": ["nominal"], "columns": "controllers"}]}, "tables[0].columns"),
    ({"title": ""}, "title"),
    ({"extra": 1}, "extra"),
])
def test_bad_manifest_field_is_one_line_naming_it(change, field):
    with pytest.raises(ConfigError) as info:
        parse_experiment("demo", manifest(**change))
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("conf/experiment/demo.yaml: ") and field in msg, msg


def test_unknown_experiment_names_the_valid_ones():
    with pytest.raises(ConfigError, match=r"experiment 'nope'.*valid: .*baselines"):
        load_experiment("nope")


# --------------------------------------------------------------------------- running what is missing


def test_finished_runs_are_skipped_and_the_others_run(tmp_path):
    exp = parse_experiment("demo", manifest())
    write_eval(tmp_path / "demo" / "nominal", "nominal", {"lqr": {"tension_mae": {"mean": 1.0, "std": 0.0}}})
    assert [s.finished for s in plan(exp, tmp_path)] == [True, False]
    calls = []

    def fake(env, argv, folder, stdout):
        calls.append(argv)
        write_eval(folder, "step", {"lqr": {"tension_mae": {"mean": 2.0, "std": 0.1}}})
        return 0

    lines: list[str] = []
    assert reproduce(exp, tmp_path, fake, lines.append) == []
    assert len(calls) == 1 and calls[0][-1] == f"hydra.run.dir={tmp_path / 'demo' / 'step'}"
    assert calls[0][:3] == [sys.executable, "-m", "r2r_cli.main"] and "case=step" in calls[0]
    assert "skipped" in lines[0] and "$ r2r eval case=step" in lines[1]
    assert read_record(tmp_path / "demo" / "step")["command"].startswith("r2r eval case=step")
    assert reproduce(exp, tmp_path, fake, lines.append) == [] and len(calls) == 1  # all finished now


def test_jobs_run_commands_at_once(tmp_path):
    """With jobs=2 the two unfinished commands run at the same time (each waits for the other)."""
    import threading

    exp = parse_experiment("demo", manifest())
    both = threading.Barrier(2, timeout=10)

    def fake(env, argv, folder, stdout):
        both.wait()  # raises BrokenBarrierError (a failure) if the other never starts alongside
        case = next(a.split("=")[1] for a in argv if a.startswith("case="))
        write_eval(folder, case, {"lqr": {"tension_mae": {"mean": 1.0, "std": 0.0}}})
        return 0

    assert reproduce(exp, tmp_path, fake, lambda s: None, jobs=2) == []
    assert all(s.finished for s in plan(exp, tmp_path))
    with pytest.raises(ConfigError, match="jobs=0"):
        reproduce(exp, tmp_path, fake, lambda s: None, jobs=0)


def test_failed_or_markerless_command_is_reported(tmp_path):
    exp = parse_experiment("demo", manifest())
    fails = reproduce(exp, tmp_path, lambda env, argv, folder, stdout: 3, lambda s: None)
    assert len(fails) == 2 and "exit code 3" in fails[0]
    fails = reproduce(exp, tmp_path, lambda env, argv, folder, stdout: 0, lambda s: None)
    assert "without writing metrics.json, run.json" in fails[0]


def test_script_output_goes_to_its_stdout_file_with_a_record(tmp_path, capsys):
    exp = parse_experiment("demo", manifest(
        runs=[{"name": "bench", "command": "DEMO_VALUE=42 python -c \"import os; print('value', os.environ['DEMO_VALUE'])\"",
               "stdout": "out.txt"}],
        tables=[{"kind": "output", "runs": ["bench"], "speed": True}]))
    assert reproduce(exp, tmp_path, subprocess_runner, lambda s: None) == []
    folder = tmp_path / "demo" / "bench"
    assert (folder / "out.txt").read_text().strip() == "value 42"
    rec = json.loads((folder / RECORD).read_text())
    assert rec["cpu"]["cores"] and rec["wall_time_s"] >= 0
    text = render_section(exp, tmp_path)
    assert "value 42" in text and "measured on" in text and "> " in text  # the CPU beside the output


# --------------------------------------------------------------------------- rendering


def test_render_of_absent_runs_says_so_and_shows_no_number(tmp_path):
    exp = parse_experiment("demo", manifest())
    text = render_section(exp, tmp_path)
    assert text.count("runs absent") == 2 and "run `r2r reproduce demo`" in text
    assert "hydra.run.dir=" in text and "±" not in text and "| Metric" not in text


def test_render_of_present_runs_shows_their_numbers(tmp_path):
    exp = parse_experiment("demo", manifest())
    write_eval(tmp_path / "demo" / "nominal", "nominal",
               {"lqr": {"tension_mae": {"mean": 0.0028331, "std": 0.0001308}, "episode_reward": {"mean": 4.989, "std": 0.0007}},
                "pi": {"tension_mae": {"mean": 0.004656, "std": 0.0003}, "episode_reward": {"mean": None, "std": None}}},
               paper={"lqr": {"tension_mae": 0.0182}})
    text = render_section(exp, tmp_path)
    assert "0.002833 ± 0.000131" in text and "paper LQR" in text and "0.0182" in text
    assert "| Mean episode reward | 4.989 ± 0.0007 | — |" in text  # an undefined value is a dash
    assert "runs absent (`step`)" in text  # the across_runs table's other run
    write_eval(tmp_path / "demo" / "step", "step", {"lqr": {"tension_mae": {"mean": 0.8078, "std": 0.01}}})
    text = render_section(exp, tmp_path)
    assert "| the step | lqr | 0.8078 ± 0.01 |" in text and "runs absent" not in text


def test_a_command_reads_another_manifests_folder_through_runs(tmp_path):
    """``{runs}`` is the root of every manifest's folders: an eval of a run another manifest trained
    gets that folder, and its own folder still comes by hydra.run.dir."""
    from r2r_toolkit.reporting.experiments import command_argv, display_command

    exp = parse_experiment("demo", manifest(runs=[{"name": "six", "command":
                                                  "r2r eval plant=six_section controller=marl checkpoint={runs}/marl/mappo_s1"}],
                                            tables=[{"kind": "metrics", "runs": ["six"]}]))
    step = plan(exp, tmp_path)[0]
    _, argv = command_argv(step.run, step.folder)
    assert f"checkpoint={tmp_path}/marl/mappo_s1" in argv and f"hydra.run.dir={tmp_path}/demo/six" in argv
    assert f"checkpoint={tmp_path}/marl/mappo_s1" in display_command(step.run, step.folder)


def test_render_reads_another_manifests_run(tmp_path):
    exp = parse_experiment("demo", manifest(tables=[{"kind": "bounds", "runs": ["bounds:step"]}]))
    text = render_section(exp, tmp_path)
    assert "`bounds:step`" in text and "`r2r reproduce bounds`" in text and "r2r bound case=step" in text


def write_training_run(folder: Path, seed: int, mae: float) -> None:
    """A fake scored ``r2r train`` member folder (config.yaml, curve, summary, final scores)."""
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(
        f"seed: {seed}\nalgo: {{total_timesteps: 1000}}\ncurriculum:\n  name: three_phase\n"
        "  phases: [{end: 0.4}, {end: 0.8}, {end: 1.0}]\n")
    (folder / "learning_curve.csv").write_text("timesteps,phase,eval_mean_reward,eval_std_reward\n1000,3,2.0,0.1\n")
    (folder / "summary.json").write_text(json.dumps({"seed": seed}))
    (folder / "final_scores.json").write_text(json.dumps(
        {"nominal": {"summary": {"tension_mae": {"mean": mae, "std": 0.001, "n": 10}}}}))


def test_render_of_a_seeds_table_from_the_present_seeds(tmp_path):
    exp = parse_experiment("demo", manifest(
        seeds=[42, 43, 44],
        runs=[{"name": "s{seed}", "command": "r2r train seed={seed}", "done": ["three_phase_s{seed}/final_scores.json"]}],
        tables=[{"kind": "seeds", "runs": ["s{seed}"], "metrics": ["nominal:tension_mae"]}]))
    for seed, mae in ((42, 0.004), (43, 0.006)):
        write_training_run(tmp_path / "demo" / f"s{seed}" / f"three_phase_s{seed}", seed, mae)
    text = render_section(exp, tmp_path)
    assert "seed=44 hydra.run.dir=" in text and "runs absent (`s44`)" in text
    assert "IQM" in text and "seeds [42, 43]" in text and "| 0.005 [" in text  # mean of the two seeds


# --------------------------------------------------------------------------- the command


def test_cli_list_and_dry_run(tmp_path):
    write_eval(tmp_path / "baselines" / "nominal", "nominal", {"lqr": {"tension_mae": {"mean": 1.0, "std": 0.0}}})
    code, out, _ = run_cli(["reproduce", "--list", "--runs", str(tmp_path)])
    assert code == 0 and "baselines" in out and "partial 1/2" in out and "absent 0/2" in out
    code, out, _ = run_cli(["reproduce", "baselines", "--dry-run", "--runs", str(tmp_path)])
    assert code == 0 and "[skip] baselines/nominal: finished" in out
    assert "$ r2r eval case=step" in out and f"hydra.run.dir={tmp_path}/baselines/step" in out


def test_cli_render_only_writes_the_page(tmp_path):
    page = tmp_path / "results.md"
    code, out, _ = run_cli(["reproduce", "all", "--render-only", "--runs", str(tmp_path / "none"), "--out", str(page)])
    text = page.read_text()
    assert code == 0 and text.startswith("# Measured results") and "r2r reproduce all --render-only" in text
    assert "runs absent" in text and "## Baselines on both test cases" in text


def test_cli_renders_one_manifest_to_a_file_as_a_page(tmp_path):
    page = tmp_path / "one.md"
    code, _, err = run_cli(["reproduce", "baselines", "--render-only", "--runs", str(tmp_path / "none"), "--out", str(page)])
    text = page.read_text()
    assert code == 0, err
    assert text.startswith("# Measured results") and "r2r reproduce baselines --render-only" in text
    code, out, _ = run_cli(["reproduce", "baselines", "--render-only", "--runs", str(tmp_path / "none")])
    assert code == 0 and not out.startswith("# Measured results")  # printed: the section alone


def test_cli_renders_several_manifests_as_one_page(tmp_path):
    page = tmp_path / "marl.md"
    code, _, err = run_cli(["reproduce", "marl,marl_lines", "--render-only", "--runs", str(tmp_path / "none"),
                            "--out", str(page)])
    text = page.read_text()
    assert code == 0, err
    assert "r2r reproduce marl,marl_lines --render-only" in text
    assert text.index("## Each roller an agent") < text.index("## Any line length")
    assert "## Baselines on both test cases" not in text


@pytest.mark.parametrize("args, words", [
    (["reproduce", "nope"], "experiment 'nope'"),
    (["reproduce"], "name an experiment"),
    (["reproduce", "baselines", "--render-only", "--dry-run"], "exclude each other"),
])
def test_cli_bad_input_is_one_error_line_and_exit_2(args, words):
    code, _, err = run_cli(args)
    assert code == 2 and err.startswith("error: ") and words in err and err.count("\n") == 1
