"""The paper's Tables 2-4 from result folders: aggregation and Markdown / LaTeX rendering.

Across seeds, a metric's value is the mean over the seeds of each seed's mean over its
evaluation episodes, and its spread the population standard deviation (ddof = 0) of those
per-seed means, the same convention the evaluation harness uses over episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from r2r_toolkit.reporting.runs import EvalRun, TrainingRun

CURRICULUM_LABELS = {"three_phase": "Curriculum", "domain_randomization": "Domain Rand.", "vanilla": "Vanilla"}

METRIC_LABELS = {
    "episode_reward": "Mean episode reward",
    "tension_mae": "Tension MAE (N)",
    "tension_rmse": "Tension RMSE (N)",
    "velocity_mae": "Velocity MAE (m/s)",
    "velocity_rmse": "Velocity RMSE (m/s)",
    "control_smoothness": "Control smoothness Var(delta a)",
    "step_mae": "Section MAE (N)",
    "step_rmse": "Section RMSE (N)",
    "rise_time": "Rise time 10-90 % (s)",
    "settling_time": "Settling time (s)",
    "overshoot_pct": "Peak overshoot (%)",
    "adjacent_max_deviation": "Adjacent max deviation (N)",
    "adjacent_settling_time": "Disturbance settling (s)",
}

TABLE2_METRICS = ["episode_reward", "tension_mae", "tension_rmse", "velocity_mae", "velocity_rmse"]
TABLE3_METRICS = ["step_mae", "step_rmse", "rise_time", "settling_time", "overshoot_pct",
                  "adjacent_max_deviation", "adjacent_settling_time"]
TABLE4_NOMINAL = ["tension_mae", "tension_rmse"]
TABLE4_STEP = ["step_mae", "rise_time", "settling_time"]


@dataclass
class Cell:
    """A table entry: mean, spread and how many values (seeds or episodes) it pools."""

    mean: float
    std: float = float("nan")
    n: int = 0

    def text(self, digits: int = 4) -> str:
        if self.mean is None or not math.isfinite(self.mean):
            return "—"
        s = f"{self.mean:.{digits}g}"
        if self.std is not None and math.isfinite(self.std) and self.n != 1:
            s += f" ± {self.std:.{max(digits - 1, 1)}g}"
        return s


@dataclass
class Table:
    """Rows = metrics, columns = labelled series (ours first, then the paper's)."""

    title: str
    metrics: list[str]
    columns: list[str]
    cells: dict[tuple[str, str], Cell] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def get(self, metric: str, column: str) -> Optional[Cell]:
        return self.cells.get((metric, column))

    def rows(self) -> list[list[str]]:
        out = []
        for m in self.metrics:
            row = [METRIC_LABELS.get(m, m)]
            for c in self.columns:
                cell = self.cells.get((m, c))
                row.append(cell.text() if cell else "—")
            out.append(row)
        return out

    def to_markdown(self) -> str:
        head = ["Metric"] + self.columns
        lines = [f"**{self.title}**", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in self.rows()]
        if self.notes:
            lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"

    def to_latex(self) -> str:
        esc = lambda s: s.replace("%", r"\%").replace("±", r"$\pm$").replace("_", r"\_").replace("—", "---")  # noqa: E731
        cols = "l" + "c" * len(self.columns)
        lines = [r"\begin{table}[h]", r"\centering", rf"\caption{{{esc(self.title)}}}", rf"\begin{{tabular}}{{{cols}}}",
                 r"\toprule", " & ".join(["Metric"] + [esc(c) for c in self.columns]) + r" \\", r"\midrule"]
        lines += [" & ".join(esc(x) for x in r) + r" \\" for r in self.rows()]
        lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
        return "\n".join(lines) + "\n"

    def to_records(self) -> list[dict]:
        """Long format for CSV: metric, column, mean, std, n."""
        return [{"metric": m, "column": c, "mean": cell.mean, "std": cell.std, "n": cell.n}
                for (m, c), cell in self.cells.items()]


def over_seeds(values: Sequence[float]) -> Cell:
    """Mean and population std of per-seed values, NaNs left out (``n`` counts the rest)."""
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return Cell(float("nan"), float("nan"), 0)
    return Cell(float(arr.mean()), float(arr.std()), int(arr.size))


def seed_cell(runs: Sequence[TrainingRun], case: str, metric: str) -> Cell:
    """Aggregate ``metric`` of ``case`` over the (finished, scored) runs."""
    vals = [r.scores[case][metric]["mean"] for r in runs if case in r.scores and metric in r.scores[case]]
    return over_seeds(vals)


def eval_cell(evals: Sequence[EvalRun], case: str, controller: str, metric: str) -> Optional[Cell]:
    """A baseline's metric from the newest evaluation folder of ``case`` that has it."""
    for ev in reversed(evals):
        if ev.case == case and controller in ev.metrics and metric in ev.metrics[controller]:
            m = ev.metrics[controller][metric]
            return Cell(float(m["mean"]) if m["mean"] is not None else float("nan"),
                        float(m["std"]) if m["std"] is not None else float("nan"), 0)
    return None


def group_by_learner_and_curriculum(runs: Sequence[TrainingRun]) -> dict[str, list[TrainingRun]]:
    """Runs keyed by :attr:`TrainingRun.group` (the paper's learners by curriculum alone), in the
    paper's curriculum order, then the other learners."""
    order = {c: i for i, c in enumerate(CURRICULUM_LABELS)}
    groups: dict[str, list[TrainingRun]] = {}
    for r in sorted(runs, key=lambda r: (not r.paper_recipe, r.learner, order.get(r.curriculum, 99), r.curriculum)):
        groups.setdefault(r.group, []).append(r)
    return groups


def comparison_table(title: str, case: str, metrics: list[str], sac_runs: Sequence[TrainingRun],
                     evals: Sequence[EvalRun], baselines: Sequence[str], paper: Optional[dict],
                     bounds: Optional[dict] = None) -> Table:
    """Table 2 / 3 layout: SAC (over seeds) and baselines, then the paper's columns and bounds."""
    cols = []
    t = Table(title, list(metrics), cols)
    by_learner: dict[str, list[TrainingRun]] = {}
    for r in sac_runs:
        name = "SAC" if r.paper_recipe else r.learner
        by_learner.setdefault(name + (" [pipeline check, quick preset]" if r.preset == "quick" else ""), []).append(r)
    for name, rs in by_learner.items():
        col = f"{name} (ours, {len(rs)} seed{'s' if len(rs) > 1 else ''})"
        cols.append(col)
        for m in metrics:
            t.cells[(m, col)] = seed_cell(rs, case, m)
    for b in baselines:
        col = f"{b.upper()} (ours)"
        present = False
        for m in metrics:
            cell = eval_cell(evals, case, b, m)
            if cell is not None:
                t.cells[(m, col)] = cell
                present = True
        if present:
            cols.append(col)
    if bounds:
        cols.append("Physical bound")
        for m in metrics:
            if m in bounds and bounds[m] is not None:
                t.cells[(m, "Physical bound")] = Cell(float(bounds[m]), n=1)
    for ctrl in ("sac", "mpc", "lqr"):
        if paper and ctrl in paper:
            col = f"paper {ctrl.upper()}"
            cols.append(col)
            for m in metrics:
                if m in paper[ctrl]:
                    t.cells[(m, col)] = Cell(float(paper[ctrl][m]), n=1)
    return t


def improvement_rows(table: Table, metric: str, reference: str) -> dict[str, float]:
    """Relative improvement (%) of each column's ``metric`` over column ``reference``: 100 (ref - x) / ref."""
    ref = table.get(metric, reference)
    out = {}
    if ref is None or not math.isfinite(ref.mean) or ref.mean == 0:
        return out
    for c in table.columns:
        cell = table.get(metric, c)
        if c != reference and cell is not None and math.isfinite(cell.mean):
            out[c] = 100.0 * (ref.mean - cell.mean) / ref.mean
    return out


def ablation_table(runs: Sequence[TrainingRun], paper: Optional[dict] = None, bounds: Optional[dict] = None) -> Table:
    """Table 4: one column per curriculum (mean ± std over seeds), then the paper's columns."""
    groups = group_by_learner_and_curriculum([r for r in runs if r.scores])
    metrics = [f"nominal:{m}" for m in TABLE4_NOMINAL] + [f"step:{m}" for m in TABLE4_STEP]
    cols: list[str] = []
    t = Table("Table 4: ablation, effect of the training strategy on SAC", metrics, cols)
    for label, rs in groups.items():
        col = f"{label} (ours, {len(rs)} seed{'s' if len(rs) > 1 else ''})"
        cols.append(col)
        for m in metrics:
            case, key = m.split(":")
            t.cells[(m, col)] = seed_cell(rs, case, key)
    if bounds:
        cols.append("Physical bound")
        for m in metrics:
            case, key = m.split(":")
            val = (bounds.get(case) or {}).get(key)
            if val is not None:
                t.cells[(m, "Physical bound")] = Cell(float(val), n=1)
    for cur in ("three_phase", "domain_randomization", "vanilla"):
        if paper and cur in paper:
            col = f"paper {CURRICULUM_LABELS[cur]}"
            cols.append(col)
            for m in metrics:
                case, key = m.split(":")
                val = (paper[cur].get(case) or {}).get(key)
                if val is not None:
                    t.cells[(m, col)] = Cell(float(val), n=1)
    for m in metrics:
        case, key = m.split(":")
        METRIC_LABELS.setdefault(m, f"{'Nominal' if case == 'nominal' else 'Step'}: {METRIC_LABELS.get(key, key)}")
    return t


VARIANT_METRICS = ["nominal:tension_mae", "nominal:episode_reward", "step:step_mae", "step:episode_reward",
                   "step:rise_time", "step:settling_time"]


def variant_table(runs: Sequence[TrainingRun], ablation: dict, metrics: Sequence[str] = VARIANT_METRICS) -> Table:
    """One column per variant of an ablation (``ablation.json``), mean ± std over its seeds.

    Runs are matched to a variant by the ``ablation_variant`` their config records; the column
    names the variant and how many seeds were scored, and the notes list each variant's overrides.
    """
    names = list(ablation.get("variants") or {})
    cols: list[str] = []
    t = Table(f"Ablation '{ablation.get('ablation')}': {ablation.get('description', '')}".rstrip(": "),
              list(metrics), cols)
    for name in names:
        rs = [r for r in runs if r.variant == name and r.scores]
        col = f"{name} ({len(rs)} seed{'s' if len(rs) != 1 else ''})"
        cols.append(col)
        for m in metrics:
            case, key = m.split(":")
            t.cells[(m, col)] = seed_cell(rs, case, key)
        ovs = ablation["variants"][name]
        t.notes.append(f"{name}: {' '.join(ovs) if ovs else '(the reference)'}"
                       + (f"; seeds {sorted(r.seed for r in rs)}" if rs else "; no scored run yet"))
    if ablation.get("base"):
        t.notes.append(f"every variant: {' '.join(ablation['base'])}")
    for m in metrics:
        case, key = m.split(":")
        METRIC_LABELS.setdefault(m, f"{'Nominal' if case == 'nominal' else 'Step'}: {METRIC_LABELS.get(key, key)}")
    return t


def disagreements(table: Table, ours: Sequence[str], paper_of: dict[str, str], rel_tol: float = 0.25) -> list[str]:
    """Plain sentences for every metric where our value and the paper's differ.

    A difference counts when it exceeds both ``rel_tol`` of the paper's value and two of our
    standard deviations. ``paper_of`` maps each of our columns to the paper column it matches.
    """
    out = []
    for col in ours:
        pcol = paper_of.get(col)
        if pcol is None or pcol not in table.columns or col not in table.columns:
            continue
        for m in table.metrics:
            a, p = table.get(m, col), table.get(m, pcol)
            if a is None or p is None or not math.isfinite(p.mean):
                continue
            label = METRIC_LABELS.get(m, m)
            if not math.isfinite(a.mean):
                out.append(f"{label}: the paper reports {p.mean:.4g} for {pcol[6:]}; ours ({col}) is undefined "
                           "(the response never reaches the level the metric needs).")
                continue
            spread = 2 * a.std if math.isfinite(a.std) else 0.0
            if abs(a.mean - p.mean) > max(rel_tol * abs(p.mean), spread):
                ratio = a.mean / p.mean if p.mean else float("inf")
                out.append(f"{label}: ours ({col}) {a.mean:.4g} vs the paper's {p.mean:.4g} ({ratio:.2g}x).")
            bound = table.get(m, "Physical bound")
            if bound is not None and math.isfinite(bound.mean) and m not in ("episode_reward",):
                if p.mean < bound.mean:
                    out.append(f"{label}: the paper's {p.mean:.4g} ({pcol[6:]}) is below the physical bound "
                               f"{bound.mean:.4g} that no controller can beat under the paper's own parameters.")
    return sorted(set(out), key=out.index)
