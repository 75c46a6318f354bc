"""The ``r2r`` command line: Typer commands that hand their overrides to Hydra."""

from __future__ import annotations

import os
import sys

import typer

app = typer.Typer(
    help="r2r-toolkit: multi-section roll-to-roll tension control. Every command takes Hydra "
    "overrides (key=value, group=choice); -m runs a Hydra multirun sweep.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

HYDRA_ARGS = {"allow_extra_args": True, "ignore_unknown_options": True}


@app.callback()
def _root() -> None:
    """r2r-toolkit command line."""


@app.command(context_settings=HYDRA_ARGS)
def plant(ctx: typer.Context) -> None:
    """Print a plant's nominal equilibrium, feed-forward torques, poles and controllability.

    Examples: r2r plant plant=six_section tension=25;
    r2r plant plant=six_section "tension=\\[28,36,20,40,24,32]"
    """
    from r2r_cli.hydra_app import check_overrides, fail
    from r2r_cli.plant_cmd import print_plant

    from r2r_toolkit.config import ConfigError, compose

    check_overrides("inspect_plant", ctx.args, multirun=False)
    try:
        print_plant(compose("inspect_plant", ctx.args))
    except ConfigError as err:
        fail(str(err))


def _split_multirun(args: list[str]) -> tuple[list[str], bool]:
    multirun = any(a in ("-m", "--multirun") for a in args)
    return [a for a in args if a not in ("-m", "--multirun")], multirun


@app.command("eval", context_settings=HYDRA_ARGS)
def eval_(ctx: typer.Context) -> None:
    """Score controllers on a seeded test case; write metrics.json, CSV, npz and figures.

    A training run: controller=sac checkpoint=<run dir> (any SAC learner: sac, fast_sac,
    residual_sac, apg; controller.model=last for its last model), controller=ppo for algo=ppo.
    Examples: r2r eval case=nominal controller=lqr;  r2r eval controller=lqr,mpc,pi -m;
    r2r eval case=step "controllers=\\[lqr,mpc,pi,feedforward]"
    """
    from r2r_cli.eval_cmd import run_eval
    from r2r_cli.hydra_app import hydra_output_dir, locked, run_hydra

    overrides, multirun = _split_multirun(list(ctx.args))
    run_hydra("eval", locked("eval", hydra_output_dir, run_eval), overrides, multirun=multirun)


@app.command(context_settings=HYDRA_ARGS)
def tune(ctx: typer.Context) -> None:
    """Grid-search a baseline's weights on the nominal case (conf/tune.yaml); write tune.csv.

    Example: r2r tune controller=lqr
    """
    from r2r_cli.eval_cmd import run_tune
    from r2r_cli.hydra_app import hydra_output_dir, locked, run_hydra

    overrides, multirun = _split_multirun(list(ctx.args))
    run_hydra("tune", locked("tune", hydra_output_dir, run_tune), overrides, multirun=multirun)


@app.command(context_settings=HYDRA_ARGS)
def train(ctx: typer.Context) -> None:
    """Train a learner with a curriculum; checkpoints, learning curve, best model, final scores.

    Learners (algo=, conf/algo/): apg (the default: analytic policy gradients through the
    differentiable line, model-based), sac (SB3 SAC, the paper's recipe), fast_sac (the same SAC,
    batched: seeds x curricula in lockstep), residual_sac (the model-free SAC with the aids that make
    it learn this line), ppo (rsl-rl PPO on the batched torch line), isac, masac, mappo, ippo (one
    agent per roller). preset=quick: a pipeline check with every learner.
    Examples: r2r train curriculum=three_phase seed=43;  r2r train -m seed=42,43,44;
    r2r train algo=sac curriculum=three_phase seed=43;  r2r train algo=residual_sac seed=43;
    r2r train algo=ppo algo.max_iterations=50;  r2r train preset=quick;  r2r train resume=<run dir>
    """
    from r2r_cli.hydra_app import hydra_output_dir, locked, run_hydra
    from r2r_cli.train_cmd import prepare_train_overrides, run_train

    overrides, multirun = _split_multirun(list(ctx.args))
    task = locked("train", lambda cfg: cfg.get("resume") or hydra_output_dir(), run_train)
    run_hydra("train", task, prepare_train_overrides(overrides, multirun), multirun=multirun)


@app.command(context_settings=HYDRA_ARGS)
def bound(ctx: typer.Context) -> None:
    """Physical limits of a case on a plant (least rise time, tracking error); write bounds.json.

    Examples: r2r bound case=step plant=three_section;  r2r bound case=nominal hydra.run.dir=out
    """
    from r2r_cli.bound_cmd import run_bound
    from r2r_cli.hydra_app import run_hydra

    overrides, multirun = _split_multirun(list(ctx.args))
    run_hydra("bound", run_bound, overrides, multirun=multirun)


@app.command("export", context_settings=HYDRA_ARGS)
def export_(ctx: typer.Context) -> None:
    """Export a trained policy's deterministic actor as ONNX and numpy weights, verified against SB3.

    Example: r2r export checkpoint=runs/train/three_phase_s43_...
    """
    from r2r_cli.hydra_app import run_hydra
    from r2r_cli.train_cmd import run_export

    run_hydra("export", run_export, list(ctx.args), multirun=False)


@app.command(context_settings=HYDRA_ARGS)
def ablate(ctx: typer.Context) -> None:
    """Train and score every variant x seed of an ablation (conf/ablation/), then table it.

    The default, ablation=curriculum, is the paper's Table 4. Finished runs are skipped and
    interrupted ones resumed when the same command runs again; a failed run is reported and the
    others go on. Every learner (algo=sac | fast_sac | residual_sac | ppo) trains the members.
    Examples: r2r ablate;  r2r ablate preset=quick seed=42;  r2r ablate ablation=warmup;
    r2r ablate algo=fast_sac (the nine runs in lockstep);  r2r ablate algo=ppo;
    r2r ablate hydra/launcher=parallel
    """
    from r2r_cli.ablate_cmd import (
        ablate_job,
        ablate_lockstep_job,
        ablation_plan,
        failed_members,
        summarise_sweep,
        summarise_variants,
    )
    from r2r_cli.hydra_app import fail, run_hydra

    from r2r_toolkit.config import ConfigError
    from r2r_toolkit.training.checkpoint import atomic_write_json

    overrides, _ = _split_multirun(list(ctx.args))
    try:
        plan = ablation_plan(overrides)
    except ConfigError as err:
        fail(str(err))
    except Exception as err:  # composition errors (unknown group choice or key)
        fail(str(err).strip().splitlines()[0])
    from r2r_toolkit.runlock import run_lock

    typer.echo(f"[ablate] {plan.name}: {', '.join(plan.variants)} x seeds {plan.seeds} -> {plan.folder}")
    try:
        with run_lock(plan.folder, "ablate"):
            atomic_write_json(plan.folder / "ablation.json", plan.record())
            for job in plan.jobs:
                task = ablate_lockstep_job if job.fast else ablate_job
                run_hydra("ablate", task, job.overrides, multirun=job.multirun)
            if plan.name == "curriculum":
                typer.echo(summarise_sweep(plan.folder))
            typer.echo(summarise_variants(plan.folder) or "")
    except ConfigError as err:
        fail(str(err))
    typer.echo(f"sweep folder: {plan.folder}  (r2r report runs=[{plan.folder}] out={plan.folder}/report)")
    failed = failed_members(plan.folder)
    if failed:
        typer.echo(f"error: ablation={plan.name}: {len(failed)} run(s) failed: {'; '.join(failed)}", err=True)
        raise SystemExit(1)


@app.command(context_settings=HYDRA_ARGS)
def report(ctx: typer.Context) -> None:
    """Regenerate the paper's Tables 2-4 and figures from result folders (Markdown, LaTeX, PNG, PDF).

    Examples: r2r report runs=[runs/ablate/paper] out=reports/paper;  r2r report runs=[runs,outputs]
    """
    from r2r_cli.ablate_cmd import run_report
    from r2r_cli.hydra_app import locked, run_hydra

    overrides, _ = _split_multirun(list(ctx.args))
    run_hydra("report", locked("report", lambda cfg: str(cfg.out), run_report), overrides, multirun=False)


@app.command()
def zoo(json_out: bool = typer.Option(False, "--json", help="print the full cards as JSON")) -> None:
    """List the policy zoo: trained actors shipped with the package (checkpoint=zoo:<name>).

    Example: r2r zoo;  r2r eval case=nominal controller=sac checkpoint=zoo:three_phase_s43
    """
    import json

    from r2r_toolkit import zoo as z

    if json_out:
        typer.echo(json.dumps(z.entries(), indent=1))
        return
    rows = z.summary_rows()
    if not rows:
        typer.echo("the zoo is empty")
        return
    head = ["name", "learner", "curriculum", "seed", "steps", "model", "nominal_tension_mae", "step_mae",
            "wall_time_min"]
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    table = [head] + [[fmt(r[k]) for k in head] for r in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    for i, r in enumerate(table):
        typer.echo("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
        if i == 0:
            typer.echo("  ".join("-" * w for w in widths))
    for r in rows:
        typer.echo(f"zoo:{r['name']}: {r['description']}")


@app.command()
def reproduce(
    experiment: str = typer.Argument("", help="a manifest of conf/experiment/ (its file name), several joined by commas (one page), or all"),
    list_only: bool = typer.Option(False, "--list", help="list the experiments and whether their runs exist"),
    render_only: bool = typer.Option(False, "--render-only", help="run nothing; absent runs are said so"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print the commands it would run, run nothing"),
    runs: str = typer.Option("", "--runs", envvar="R2R_RUNS",
                             help="root of the run folders (<root>/<experiment>/<run>); default runs/experiments"),
    out: str = typer.Option("", "--out", help="write the Markdown here instead of printing it"),
    jobs: int = typer.Option(1, "--jobs", help="commands run at once (independent runs; at most the cores)"),
) -> None:
    """Run an experiment's missing commands (conf/experiment/<name>.yaml), then render its section.

    Each command is printed before it runs; one whose run folder holds its completion markers
    (metrics.json and run.json for eval, bounds.json for bound, summary.json or the manifest's
    `done` files for train) is skipped. Run it from the repository root.
    Examples: r2r reproduce --list;  r2r reproduce baselines;  r2r reproduce all --dry-run;
    r2r reproduce all --render-only --out docs/results.md;  R2R_RUNS=/data/r2r r2r reproduce mismatch
    """
    from r2r_cli.reproduce_cmd import run_reproduce

    run_reproduce(experiment, list_only, render_only, dry_run, runs, out, jobs)


def main() -> None:
    """Console-script entry point; errors are one line unless R2R_DEBUG=1."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as err:  # last resort: one line, not a traceback
        if os.environ.get("R2R_DEBUG"):
            raise
        typer.echo(f"error: {type(err).__name__}: {err}", err=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
