"""``r2r report``: regenerate the paper's tables and figures from result folders.

The report folder gets ``index.md`` (every table and figure, and a plain list of where our
numbers and the paper's disagree), ``tables/*.md|tex|csv`` and ``figures/*.png|pdf``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Optional, Sequence

from r2r_toolkit.reporting.figures import diagnostics_figure, learning_curve, trajectory_figures
from r2r_toolkit.reporting.runs import EvalRun, discover, load_trajectories
from r2r_toolkit.reporting.stats import BASELINES, DEFAULT_REPS, DEFAULT_SEED, group_runs, seed_report
from r2r_toolkit.reporting.tables import (
    CURRICULUM_LABELS,
    TABLE2_METRICS,
    TABLE3_METRICS,
    Table,
    ablation_table,
    comparison_table,
    disagreements,
    improvement_rows,
    variant_table,
)


def find_bounds(paths: Sequence[Path]) -> dict[str, dict]:
    """``{case: metrics}`` from every ``bounds.json`` at or below ``paths`` (``r2r bound`` output)."""
    out = {}
    for root in paths:
        for p in sorted(Path(root).rglob("bounds.json")):
            try:
                d = json.loads(p.read_text())
                out[str(d["case"])] = dict(d["metrics"])
            except (OSError, ValueError, KeyError):
                continue
    return out


def find_ablations(paths: Sequence[Path]) -> list[tuple[Path, dict]]:
    """``(folder, ablation.json content)`` of every ``r2r ablate`` folder at or below ``paths``."""
    import json

    found, seen = [], set()
    for root in paths:
        root = Path(root)
        for f in sorted([root / "ablation.json"] + list(root.rglob("ablation.json"))):
            if f.is_file() and f.resolve() not in seen:
                seen.add(f.resolve())
                try:
                    found.append((f.parent.resolve(), json.loads(f.read_text())))
                except ValueError:
                    continue
    return found


def run_baselines(cases: Sequence[str], controllers: Sequence[str], out_dir: Path,
                  overrides: Sequence[str] = ()) -> list[EvalRun]:
    """Evaluate the baselines on ``cases`` with the harness (same seeds as every other controller)."""
    from r2r_toolkit.config import compose
    from r2r_toolkit.evaluation import evaluate
    from r2r_toolkit.evaluation.results import write_results
    from r2r_toolkit.reporting.runs import load_eval_run

    runs = []
    for case in cases:
        cfg = compose("eval", [f"case={case}", f"controllers=[{','.join(controllers)}]", "figures=false", *overrides])
        ev = evaluate(cfg)
        folder = out_dir / "baselines" / case
        write_results(ev, folder)
        runs.append(load_eval_run(folder))
    return runs


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _save_table(t: Table, out: Path, stem: str) -> None:
    import pandas as pd

    _write(out / f"{stem}.md", t.to_markdown())
    _write(out / f"{stem}.tex", t.to_latex())
    tmp = out / f".{stem}.csv.tmp"
    pd.DataFrame(t.to_records()).to_csv(tmp, index=False)
    tmp.replace(out / f"{stem}.csv")


def _paper_of(table: Table, mapping: dict[str, str]) -> dict[str, str]:
    out = {}
    for col in table.columns:
        for key, pcol in mapping.items():
            if col.lower().startswith(key):
                out[col] = pcol
    return out


def build_report(paths: Sequence[Path], out_dir: Path, paper: Optional[dict] = None,
                 baselines: Sequence[str] = ("mpc", "lqr"), evaluate_missing: bool = True,
                 baseline_overrides: Sequence[str] = (),
                 main_curriculum: str = "three_phase", episode: int = 0,
                 stats_baselines: Sequence[str] = BASELINES, stats_reps: int = DEFAULT_REPS,
                 stats_seed: int = DEFAULT_SEED, stats_min_seeds: int = 2) -> Path:
    """Write the report for the result folders under ``paths`` into ``out_dir``; return index.md.

    Parameters
    ----------
    paths : sequence of Path
        Folders holding training runs (``r2r train`` / ``r2r ablate``), evaluations (``r2r eval``)
        and bounds (``r2r bound``), searched recursively.
    paper : dict, optional
        The paper's numbers: ``nominal`` and ``step`` (from the case configs) and ``ablation``.
    baselines : sequence of str
        Baseline controllers for Tables 2-3; evaluated with the harness when no folder has them.
    evaluate_missing : bool
        Run the missing baseline evaluations (written under ``out_dir/baselines``).
    baseline_overrides : sequence of str
        Extra ``eval`` overrides for those evaluations (e.g. ``case.n_episodes=3``).
    main_curriculum : str
        Curriculum whose runs are "SAC" in Tables 2-3 (the paper's proposal).
    stats_baselines : sequence of str
        Controllers beside the multi-seed statistics (:mod:`r2r_toolkit.reporting.stats`),
        scored on the runs' own evaluation episodes (with the harness where no folder has them
        and ``evaluate_missing``).
    stats_reps, stats_seed : int
        Bootstrap resamples and numpy seed of those statistics' intervals.
    stats_min_seeds : int
        Fewest seeds a group (an ablation variant, else a learner and curriculum) needs to be in
        them; the groups with fewer are named in a note.
    """
    paper = paper or {}
    out_dir = Path(out_dir)
    train, evals = discover(paths)
    bounds = find_bounds(paths)
    scored = [r for r in train if r.scores]
    main = [r for r in scored if r.curriculum == main_curriculum]
    for case in ("nominal", "step"):
        have = {c for ev in evals if ev.case == case for c in ev.metrics}
        missing = [b for b in baselines if b not in have]
        if missing and evaluate_missing:
            evals += run_baselines([case], missing, out_dir, baseline_overrides)
    tdir, fdir = out_dir / "tables", out_dir / "figures"
    md = ["# Reproduction report", "",
          "Regenerated by `r2r report` from the result folders below. Columns labelled *paper* are the "
          "paper's reported numbers, quoted as the paper's; every other number was measured by this "
          "toolkit. Cells are mean ± std (over seeds for SAC, over the 10 seeded episodes for baselines).", "",
          "Result folders:", ""]
    md += [f"- training run `{r.path}` ({r.curriculum}, seed {r.seed}, "
           f"{'finished' if r.finished else 'unfinished'})" for r in train]
    md += [f"- evaluation `{e.path}` ({e.case}: {', '.join(e.metrics)})" for e in evals]
    md += [f"- bounds for case `{c}`" for c in bounds]
    problems: list[str] = []

    t2 = comparison_table("Table 2: nominal tracking (Test Case 1)", "nominal", TABLE2_METRICS, main, evals,
                          baselines, paper.get("nominal"), bounds.get("nominal"))
    lqr_col = next((c for c in t2.columns if c.startswith("LQR")), None)
    for metric in ("tension_mae", "tension_rmse"):
        if lqr_col:
            imp = improvement_rows(t2, metric, lqr_col)
            if imp:
                t2.notes.append(f"Improvement in {metric} vs {lqr_col}: " + ", ".join(
                    f"{c} {v:+.1f} %" for c, v in imp.items() if not c.startswith(("paper", "Physical"))))
    _save_table(t2, tdir, "table2_nominal")
    problems += disagreements(t2, t2.columns, _paper_of(t2, {"sac": "paper SAC", "mpc": "paper MPC", "lqr": "paper LQR"}))

    t3 = comparison_table("Table 3: step response of section 2, 20 N -> 40 N (Test Case 2)", "step",
                          TABLE3_METRICS, main, evals, baselines, paper.get("step"), bounds.get("step"))
    _save_table(t3, tdir, "table3_step")
    problems += disagreements(t3, t3.columns, _paper_of(t3, {"sac": "paper SAC", "mpc": "paper MPC", "lqr": "paper LQR"}))

    t4 = ablation_table(scored, paper.get("ablation"), bounds)
    _save_table(t4, tdir, "table4_ablation")
    mapping = {CURRICULUM_LABELS[c].lower(): f"paper {CURRICULUM_LABELS[c]}" for c in CURRICULUM_LABELS}
    problems += disagreements(t4, t4.columns, _paper_of(t4, mapping))

    md += ["", "## Tables", ""]
    for t in (t2, t3, t4):
        md += [t.to_markdown(), ""]
    ablations = find_ablations(paths)
    for folder, info in ablations:
        inside = [r for r in scored if folder in r.path.resolve().parents]
        tv = variant_table(inside, info)
        _save_table(tv, tdir, f"ablation_{info['ablation']}")
        md += [f"Ablation folder `{folder}`:", "", tv.to_markdown(), ""]

    def stats_label(r) -> str:
        """An ablation's variant as ``<ablation>:<variant>`` (names recur across ablations)."""
        for folder, info in ablations:
            if r.variant and folder in r.path.resolve().parents:
                return f"{info['ablation']}:{r.variant}"
        return r.variant or r.group

    groups = group_runs(scored, stats_label)
    several = {k: v for k, v in groups.items() if len(v) >= stats_min_seeds}
    few = [f"{k} ({len(v)} seed{'s' if len(v) != 1 else ''})" for k, v in groups.items() if k not in several]
    sr = seed_report(several, tdir, fdir, title="Multi-seed statistics: IQM and mean over seeds, 95 % bootstrap "
                     "intervals (rliable), baselines on the same episodes", baselines=stats_baselines,
                     baseline_dir=out_dir / "baselines", evals=evals, evaluate_missing=evaluate_missing,
                     reps=stats_reps, seed=stats_seed,
                     notes=[f"left out, fewer than {stats_min_seeds} seeds: {', '.join(few)}"] if few else [])
    if sr is not None:
        md += ["## Multi-seed statistics", "", sr.markdown]
        if sr.figures:
            md += ["Performance profiles over seeds (fraction of runs whose error is at most the threshold "
                   "tau; bands: 95 % bootstrap; dashed: baselines):", "", f"![](figures/{sr.figures[0].name})"]
        md += [""]

    md += ["## Figures", ""]
    if train:
        base_reward = {}
        for b in baselines:
            cell = t2.get("episode_reward", f"{b.upper()} (ours)")
            if cell is not None and math.isfinite(cell.mean):
                base_reward[b] = cell.mean
        learning_curve(train, fdir, base_reward)
        md += ["Learning curve (evaluation reward on the current phase's distribution; dotted lines: phase "
               "switches; dashed: baselines' nominal episode reward):", "", "![](figures/learning_curve.png)", ""]
        if diagnostics_figure(train, fdir):
            md += ["SAC instruments at every evaluation (`diagnostics.csv` of each run; see "
                   "docs/sac_diagnosis.md): temperature, policy std, critic loss, Q against the Monte-Carlo "
                   "return of the same states, training-episode reward, fraction of episodes ended at a hard "
                   "limit:", "", "![](figures/sac_diagnostics.png)", ""]
    for case in ("nominal", "step"):
        series: dict[str, Any] = {}
        if main and main[0].trajectories(case):
            label = main[0].model_label  # the learner's label of its models in the final evaluation
            traj = load_trajectories(main[0].trajectories(case), label)
            if "T" in traj:
                series[label] = traj
        for ev in evals:
            if ev.case == case and ev.trajectories():
                for b in baselines:
                    if b in ev.metrics and b not in series:
                        series[b] = load_trajectories(ev.trajectories(), b)
        if series:
            trajectory_figures(series, fdir, case, episode=episode)
            md += [f"Case `{case}`, episode {episode}:", ""]
            md += [f"![](figures/{case}_{k}.png)" for k in ("tension", "velocity", "tracking_error", "control")] + [""]

    md += ["## Where our numbers and the paper's disagree", ""]
    md += [f"- {p}" for p in problems] if problems else ["- No metric differs by more than 25 % and 2 std."]
    index = out_dir / "index.md"
    _write(index, "\n".join(md) + "\n")
    return index
