"""``r2r reproduce``: run an experiment manifest's missing commands, then render its section.

The manifests, their schema and the run logic are :mod:`r2r_toolkit.reporting.experiments`; the
Markdown is :mod:`r2r_toolkit.reporting.experiment_tables`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from r2r_toolkit.config import ConfigError


def _experiments(name: str) -> list:
    """The manifests ``name`` selects (``all``: every one; ``a,b``: those, in that order), checked."""
    from r2r_toolkit.reporting.experiments import experiment_names, load_all, load_experiment

    if name == "all":
        if not experiment_names():
            raise ConfigError("no manifests in conf/experiment/")
        return load_all()
    return [load_experiment(n.strip()) for n in name.split(",")]


def list_experiments(root: Path) -> str:
    """One line per manifest: its name, whether its runs are present (finished / all), its title."""
    from r2r_toolkit.reporting.experiments import load_all, plan

    rows = []
    for exp in load_all():
        steps = plan(exp, root)
        done = sum(s.finished for s in steps)
        state = "present" if done == len(steps) else ("absent" if done == 0 else "partial")
        rows.append((exp.name, f"{state} {done}/{len(steps)}", exp.title))
    w0, w1 = (max(len(r[i]) for r in rows) for i in (0, 1))
    return "\n".join(f"{a.ljust(w0)}  {b.ljust(w1)}  {c}" for a, b, c in rows) + f"\n(run folders under {root}/)"


def dry_run(experiments: list, root: Path) -> str:
    """The commands ``r2r reproduce`` would run (``$ ...``) and those it would skip (``[skip] ...``)."""
    from r2r_toolkit.reporting.experiments import plan

    lines = []
    for exp in experiments:
        for s in plan(exp, root):
            lines.append(f"[skip] {exp.name}/{s.run.name}: finished" if s.finished else f"$ {s.display}")
    return "\n".join(lines)


def render(experiments: list, root: Path, whole_page: bool, out: Optional[str], names: str = "all") -> str:
    """The Markdown: a page (``all``, several manifests ``a,b``, or any written to a file) or one
    experiment's section (printed)."""
    from r2r_toolkit.reporting.experiment_tables import render_page, render_section

    if whole_page:
        return render_page(experiments, root, out, names)
    return "\n".join(render_section(e, root) for e in experiments)


def _write(out: str, text: str) -> None:
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def run_reproduce(name: str, list_only: bool, render_only: bool, dry: bool, runs: str, out: str,
                  jobs: int = 1) -> None:
    """The ``r2r reproduce`` command (its options as in ``cli/main.py``)."""
    from r2r_cli.hydra_app import fail

    from r2r_toolkit.reporting.experiments import reproduce, runs_root

    root = runs_root(runs or None)
    try:
        if list_only:
            typer.echo(list_experiments(root))
            return
        if not name:
            fail("reproduce: name an experiment (r2r reproduce --list shows them), or all")
        if render_only and dry:
            fail("reproduce: --render-only and --dry-run exclude each other")
        experiments = _experiments(name)
        if dry:
            typer.echo(dry_run(experiments, root))
            return
        if jobs < 1:
            fail(f"reproduce: --jobs={jobs}: must be an integer >= 1")
        failures = [] if render_only else [f for e in experiments
                                           for f in reproduce(e, root, echo=typer.echo, jobs=jobs)]
        # a page (its header names the command that renders it) for all, several manifests, or a file
        text = render(experiments, root, name == "all" or len(experiments) > 1 or bool(out), out or None, name)
    except ConfigError as err:
        fail(str(err))
    if out:
        _write(out, text)
        typer.echo(f"wrote {out}")
    else:
        typer.echo(text)
    if failures:
        typer.echo(f"error: reproduce: {len(failures)} command(s) failed: {'; '.join(failures)}", err=True)
        raise SystemExit(1)
