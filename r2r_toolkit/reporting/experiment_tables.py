"""Markdown of an experiment manifest's section (:mod:`r2r_toolkit.reporting.experiments`).

Each table is rendered from the files its run folders hold, through the project's table code:
:class:`~r2r_toolkit.reporting.tables.Table` and :class:`~r2r_toolkit.reporting.tables.Cell` (mean ±
std over episodes), :func:`r2r_toolkit.bounds.report.render_markdown` (``r2r bound``) and
:mod:`r2r_toolkit.reporting.stats` (IQM and mean over seeds, rliable intervals). Above each table
is the block of commands that made its folders; a table whose folders are absent says so
(``runs absent: run `r2r reproduce <name>```) and shows no number.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Optional, Sequence

from r2r_toolkit.reporting.experiments import (
    DEFAULT_ROOT,
    Experiment,
    RunRef,
    TableSpec,
    display_command,
    read_record,
    resolve,
)
from r2r_toolkit.reporting.runs import EvalRun, load_eval_run
from r2r_toolkit.reporting.tables import METRIC_LABELS, Cell, Table, eval_cell

PAPER_COLUMNS = ("sac", "mpc", "lqr")  #: the paper's columns a metrics table adds, in this order


# --------------------------------------------------------------------------- labels and cells


def metric_label(metric: str) -> str:
    """The metric's table label with its unit (``Tension MAE (N)``; ``tension_mae_s2 (N)``)."""
    if metric in METRIC_LABELS:
        return METRIC_LABELS[metric]
    from r2r_toolkit.reporting.stats import unit

    u = unit(metric)
    return f"{metric} ({u})" if u and u != "-" else metric


def _eval(ref: RunRef) -> EvalRun:
    ev = load_eval_run(ref.folder)
    if ev is None:
        raise FileNotFoundError(f"{ref.folder}: not an evaluation folder (metrics.json, run.json)")
    return ev


def _cell(ev: EvalRun, controller: str, metric: str) -> Optional[Cell]:
    return eval_cell([ev], ev.case, controller, metric)


def _text(cell: Optional[Cell]) -> str:
    return cell.text() if cell is not None else "—"


def _markdown(head: Sequence[str], rows: Sequence[Sequence[str]], title: str = "") -> str:
    lines = ([f"**{title}**", ""] if title else []) + ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


# --------------------------------------------------------------------------- the table kinds


def metrics_table(spec: TableSpec, refs: Sequence[RunRef]) -> str:
    """One ``r2r eval`` folder: a row per metric, a column per controller (mean ± std over its
    episodes), then the paper's columns (the case's ``paper`` numbers, from run.json)."""
    ev = _eval(refs[0])
    ctrls = list(spec.controllers or ev.metrics)
    metrics = list(spec.metrics or dict.fromkeys(m for c in ctrls for m in ev.metrics.get(c, {})))
    t = Table(spec.title or f"Case `{ev.case}`", metrics, list(ctrls))
    for c in ctrls:
        for m in metrics:
            cell = _cell(ev, c, m)
            if cell is not None:
                t.cells[(m, c)] = cell
    for p in PAPER_COLUMNS if spec.paper else ():
        if p in (ev.paper or {}):
            col = f"paper {p.upper()}"
            t.columns.append(col)
            for m in metrics:
                if ev.paper[p].get(m) is not None:
                    t.cells[(m, col)] = Cell(float(ev.paper[p][m]), n=1)
    return t.to_markdown()


def across_runs_table(spec: TableSpec, refs: Sequence[RunRef]) -> str:
    """Several ``r2r eval`` folders: a row per (run, controller) and a column per metric, or
    (``columns: controllers``) a row per run and a column per controller of the one metric."""
    evals = [(ref, _eval(ref)) for ref in refs]
    if spec.columns == "controllers":
        metric = spec.metrics[0]
        ctrls = list(spec.controllers or dict.fromkeys(c for _, ev in evals for c in ev.metrics))
        rows = [[ref.run.label] + [_text(_cell(ev, c, metric)) for c in ctrls] for ref, ev in evals]
        return _markdown(["Run"] + ctrls, rows, spec.title or metric_label(metric))
    rows = []
    for ref, ev in evals:
        ctrls = [c for c in (spec.controllers or ev.metrics) if c in ev.metrics]
        metrics = spec.metrics or list(dict.fromkeys(m for c in ctrls for m in ev.metrics[c]))
        rows += [[ref.run.label, c] + [_text(_cell(ev, c, m)) for m in metrics] for c in ctrls]
    metrics = spec.metrics or list(dict.fromkeys(m for _, ev in evals for c in ev.metrics for m in ev.metrics[c]))
    return _markdown(["Run", "Controller"] + [metric_label(m) for m in metrics], rows, spec.title)


def bounds_table(spec: TableSpec, refs: Sequence[RunRef]) -> str:
    """``r2r bound`` folders: the bounds' own Markdown (:func:`r2r_toolkit.bounds.report.render_markdown`)."""
    from r2r_toolkit.bounds.compute import load_bounds
    from r2r_toolkit.bounds.report import render_markdown

    text = render_markdown([load_bounds(ref.folder / "bounds.json") for ref in refs])
    return (f"**{spec.title}**\n\n" if spec.title else "") + text.rstrip() + "\n"


def seeds_table(spec: TableSpec, refs: Sequence[RunRef], baselines: Sequence[RunRef]) -> str:
    """Training folders: IQM and mean over seeds with 95 % bootstrap intervals
    (:mod:`r2r_toolkit.reporting.stats`), the baselines of ``baselines`` (``r2r eval`` folders on
    the same episodes) beside them; nothing is evaluated here."""
    from r2r_toolkit.reporting.runs import discover
    from r2r_toolkit.reporting.stats import (
        BASELINES,
        group_baselines,
        group_runs,
        seed_scores,
        stats_markdown,
        stats_table,
        with_model_groups,
    )

    train, _ = discover([ref.folder for ref in refs])
    groups = group_runs(train)
    scores = seed_scores(groups, list(spec.metrics) or None)
    if not scores:
        return "*The run folders hold no scored run (final_scores.json).*\n"
    evals = [ev for ev in (load_eval_run(b.folder) for b in baselines) if ev is not None]
    wanted = list(spec.metrics) or [f"{c}:{m}" for s in scores.values() for c, ms in s.items() for m in ms]
    vb, notes = group_baselines(with_model_groups(groups, scores), list(spec.controllers or BASELINES), None, evals,
                                evaluate_missing=False, metrics=wanted)
    seeds = [f"{k}: seeds {[r.seed for r in groups[k]]}" for k in scores if k in groups]
    table = stats_table(scores, variant_baselines=vb)
    return stats_markdown(table, spec.title or "Multi-seed statistics (rliable)", ["; ".join(seeds), *notes])


def output_table(spec: TableSpec, refs: Sequence[RunRef]) -> str:
    """A command's printed output (or a JSON file), verbatim in a code block."""
    ref = refs[0]
    path = ref.folder / (spec.file or ref.run.stdout or "")
    text = path.read_text().strip()
    if path.suffix == ".json":
        text = json.dumps(json.loads(text), indent=1)
    return (f"**{spec.title}**\n\n" if spec.title else "") + f"```\n{text}\n```\n"


# --------------------------------------------------------------------------- a table with its commands


def cpu_lines(refs: Sequence[RunRef]) -> str:
    """Where the table's times were measured: the CPU (and load) each folder's record names."""
    from r2r_toolkit.cpu import CPU_FEATURES

    out = []
    for ref in refs:
        rec = read_record(ref.folder)
        if rec is None:
            out.append(f"- `{ref.run.name}`: CPU not recorded (the folder was not made by `r2r reproduce`).")
            continue
        cpu = rec.get("cpu") or {}
        feats = ", ".join(cpu.get("features") or []) or f"none of {', '.join(CPU_FEATURES)}"
        load = rec.get("load_average_1min_at_start")
        out.append(f"- `{ref.run.name}`: measured on {cpu.get('model', '?')}, {cpu.get('cores', '?')} cores, "
                   f"features {feats}" + (f"; 1-min load average {load:.2f} when it started" if load is not None
                                          else "") + f"; finished {rec.get('finished', '?')}.")
    return "Speeds depend on the CPU and its load:\n\n" + "\n".join(out) + "\n"


def command_block(refs: Sequence[RunRef]) -> str:
    """A bash block of the commands that made ``refs``' folders (``r2r reproduce`` runs them)."""
    lines = list(dict.fromkeys(display_command(r.run, r.folder) for r in refs))
    return "```bash\n" + "\n".join(lines) + "\n```\n"


def absent_note(exp: Experiment, refs: Sequence[RunRef]) -> str:
    """``runs absent: run `r2r reproduce <name>``` for the absent folders (their manifests named)."""
    missing = [r for r in refs if not r.finished()]
    owners = list(dict.fromkeys(r.experiment for r in missing))
    how = " and ".join(f"`r2r reproduce {o}`" for o in owners)
    names = ", ".join(f"`{r.run.name}`" if r.experiment == exp.name else f"`{r.experiment}:{r.run.name}`"
                      for r in missing)
    return f"*runs absent ({names}): run {how}.*\n"


def render_table(exp: Experiment, spec: TableSpec, root: Path) -> str:
    """One table of ``exp``: its commands, then the table from the present folders, or the absent note."""
    refs = [resolve(exp, r, root) for r in spec.runs]
    base = [resolve(exp, r, root) for r in spec.baselines]
    present = [r for r in refs if r.finished()]
    parts = [command_block(refs + base)]
    if not present:
        return "\n".join(parts + [(f"**{spec.title}**\n\n" if spec.title else "") + absent_note(exp, refs + base)])
    render = {"metrics": metrics_table, "across_runs": across_runs_table, "bounds": bounds_table,
              "output": output_table}.get(spec.kind)
    body = seeds_table(spec, present, [b for b in base if b.finished()]) if render is None else render(spec, present)
    parts.append(body)
    if len(present) < len(refs) or any(not b.finished() for b in base):
        parts.append(absent_note(exp, refs + base))
    if spec.speed:
        parts.append(cpu_lines(present))
    if spec.note:
        parts.append(spec.note.strip() + "\n")
    return "\n".join(parts)


def render_section(exp: Experiment, root: Path) -> str:
    """The ``## `` section of one experiment (Markdown)."""
    parts = [f"## {exp.title}\n"]
    if exp.description:
        parts.append(" ".join(exp.description.split()) + "\n")
    parts.append(f"Manifest `conf/experiment/{exp.name}.yaml`; `r2r reproduce {exp.name}` runs what is missing "
                 f"and renders this section.\n")
    parts += [render_table(exp, spec, root) for spec in exp.tables]
    return "\n".join(parts)


def page_command(root: Path, out: Optional[str], names: str = "all") -> str:
    """The command that renders the page (printed at its top): ``names`` is ``all`` or a comma list."""
    runs = "" if str(root) == DEFAULT_ROOT else f" --runs {shlex.quote(str(root))}"
    return f"r2r reproduce {names} --render-only{runs}" + (f" --out {shlex.quote(str(out))}" if out else "")


def render_page(experiments: Sequence[Experiment], root: Path, out: Optional[str] = None,
                names: str = "all") -> str:
    """``docs/results.md`` (``names`` = ``all``) or a page of some manifests: a header naming the
    command that rendered it, then each section."""
    head = ["# Measured results", "",
            "Rendered from the experiment manifests in `conf/experiment/` by", "", "```bash",
            page_command(root, out, names), "```", "",
            "Each section is one manifest: `r2r reproduce <name>` runs its missing commands and renders it. "
            "Every number sits below the command that produced it (the command names its run folder); cells "
            "are mean ± std over a case's seeded episodes unless a table says otherwise, and columns labelled "
            "*paper* quote the paper. A table whose run folders were not on the machine that rendered this "
            "page says *runs absent* instead of showing numbers. Times name the CPU they were measured on.", ""]
    return "\n".join(head) + "\n" + "\n".join(render_section(e, root) for e in experiments)
