"""Multi-seed statistics with rliable: IQM, mean, 95 % stratified-bootstrap intervals, profiles.

A *score* here is one number per training run (seed): the run's mean of a metric over the
evaluation episodes of a test case (``<run>/final_eval/<case>/metrics.json``, written by the
evaluation harness). Each (variant, case, metric) is one rliable "task" with ``n_seeds`` runs and
is summarised on its own, in the metric's own unit: errors (MAE, RMSE, times, overshoot) are
lower-is-better, ``episode_reward`` is higher-is-better, and no metric is mixed with another.

The baselines (LQR, MPC, PI, feed-forward) are deterministic controllers scored by the same
harness on the same episodes (the case's seed, hence the same noise, as every run of the
variant), so each has one value per (case, metric), shown beside the variant's estimates.

Bootstrap intervals are percentile intervals of rliable's stratified bootstrap. rliable draws
its resamples from numpy's *global* generator (its ``random_state`` argument does not reach the
resampling), so every estimate here seeds that generator with ``seed`` and restores its previous
state afterwards: the same scores always give the same intervals.

rliable and matplotlib are imported only inside the functions that use them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Optional, Sequence

import numpy as np

from r2r_toolkit.reporting.runs import EvalRun, TrainingRun, read_metrics
from r2r_toolkit.reporting.tables import METRIC_LABELS

DEFAULT_REPS = 2000  #: bootstrap resamples of every interval
DEFAULT_SEED = 0  #: numpy seed of every bootstrap
CONFIDENCE = 0.95  #: interval coverage
BASELINES = ("lqr", "mpc", "pi", "feedforward")  #: controllers scored beside the variants
HIGHER_IS_BETTER = frozenset({"episode_reward"})  #: every other metric is an error or a time (lower is better)
#: metrics tabled per case (``case:metric``); a case not listed gets :data:`OTHER_CASE_METRICS`
CASE_METRICS = {"nominal": ("tension_mae", "tension_rmse", "velocity_mae", "episode_reward"),
                "step": ("step_mae", "rise_time", "settling_time", "episode_reward")}
OTHER_CASE_METRICS = ("tension_mae", "episode_reward")
PROFILE_METRICS = ("tension_mae", "step_mae")  #: metrics drawn as performance profiles
SHORT_NAMES = {"tension_mae": "tension MAE", "tension_rmse": "tension RMSE", "velocity_mae": "velocity MAE",
               "velocity_rmse": "velocity RMSE", "step_mae": "section MAE", "step_rmse": "section RMSE",
               "episode_reward": "episode reward", "rise_time": "rise time", "settling_time": "settling time"}
STAT_COLUMNS = ["variant", "case", "metric", "unit", "better", "n_seeds", "n_undefined", "iqm", "iqm_lo", "iqm_hi",
                "mean", "mean_lo", "mean_hi"]

#: per-seed scores: variant -> case -> metric -> one value per seed (NaN/None: undefined for that seed)
Scores = Mapping[str, Mapping[str, Mapping[str, Sequence[Optional[float]]]]]
#: baselines: controller -> case -> metric -> its value on the same episodes
BaselineScores = Mapping[str, Mapping[str, Mapping[str, Optional[float]]]]


def unit(metric: str) -> str:
    """SI unit of ``metric`` as the evaluation harness reports it ("-" where it has none)."""
    from r2r_toolkit.evaluation.results import UNITS

    base = metric.rsplit("_s", 1)[0] if metric.rsplit("_s", 1)[-1].isdigit() else metric
    return UNITS.get(base, "")


def lower_is_better(metric: str) -> bool:
    """True for errors, times and overshoot; False for ``episode_reward``."""
    return metric not in HIGHER_IS_BETTER


@contextlib.contextmanager
def seeded(seed: int) -> Iterator[None]:
    """Seed numpy's global generator (which rliable's bootstrap draws from), restore it after;
    rliable's one INFO line per estimate (absl logging) is held back meanwhile."""
    import logging

    absl = logging.getLogger("absl")
    state, level = np.random.get_state(), absl.level
    np.random.seed(int(seed))
    absl.setLevel(max(level, logging.WARNING))
    try:
        yield
    finally:
        np.random.set_state(state)
        absl.setLevel(level)


def _rliable():
    """``(library, metrics)`` of rliable, imported without absl's handler on the root logger.

    Importing absl (rliable logs through it) creates a handler bound to the ``sys.stderr`` of that
    moment; where that stream is later closed (a test's capture, a redirected CLI), the next
    ``logging`` reconfiguration (Hydra's, at every command) flushes it and the process dies. The
    handler is pointed at the process's own stderr instead."""
    import sys

    from rliable import library, metrics

    try:
        import absl.logging

        absl.logging.get_absl_handler().python_handler.stream = sys.__stderr__ or sys.stderr
    except (ImportError, AttributeError):  # pragma: no cover - rliable depends on absl
        pass
    return library, metrics


def _finite(values: Sequence[Optional[float]]) -> np.ndarray:
    arr = np.asarray([np.nan if v is None else float(v) for v in values], dtype=float)
    return arr[np.isfinite(arr)]


def interval_estimates(scores: Any, reps: int = DEFAULT_REPS, seed: int = DEFAULT_SEED,
                       confidence: float = CONFIDENCE) -> dict[str, float]:
    """IQM and mean of per-seed scores with stratified-bootstrap confidence intervals.

    Parameters
    ----------
    scores : array_like, shape (n_runs,) or (n_runs, n_tasks)
        Finite scores in the metric's unit (e.g. N for a tension MAE), one row per seed. A 1-D
        array is one task. Tasks are pooled by rliable's aggregates, so pass one metric only.
    reps : int
        Bootstrap resamples (rliable's ``reps``).
    seed : int
        Seed of numpy's global generator for the resampling (restored afterwards).
    confidence : float
        Interval coverage, in (0, 1).

    Returns
    -------
    dict
        ``n_seeds``; ``iqm`` (``rliable.metrics.aggregate_iqm``: the 25 % trimmed mean over all
        runs and tasks; with fewer than 4 runs nothing is trimmed and it equals the mean),
        ``mean`` (``rliable.metrics.aggregate_mean``), both in the scores' unit, and their
        percentile-interval bounds ``iqm_lo``, ``iqm_hi``, ``mean_lo``, ``mean_hi``
        (``rliable.library.get_interval_estimates``; NaN with fewer than 2 runs).

    Raises
    ------
    ValueError
        On an empty or non-finite ``scores``, ``reps`` < 1 or ``confidence`` outside (0, 1).
    """
    library, metrics = _rliable()

    arr = np.asarray(scores, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"stats: scores must be (n_runs, n_tasks) with at least one run, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("stats: scores must be finite (leave out the seeds where a metric is undefined)")
    if int(reps) < 1:
        raise ValueError(f"stats: reps={reps} must be >= 1")
    if not 0.0 < float(confidence) < 1.0:
        raise ValueError(f"stats: confidence={confidence} must lie in (0, 1)")

    def aggregates(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    n = int(arr.shape[0])
    nan = float("nan")
    if n < 2:  # a bootstrap of one run is that run: no interval
        iqm, mean = aggregates(arr)
        return {"n_seeds": n, "iqm": float(iqm), "iqm_lo": nan, "iqm_hi": nan,
                "mean": float(mean), "mean_lo": nan, "mean_hi": nan}
    with seeded(seed):
        points, intervals = library.get_interval_estimates({"x": arr}, aggregates, reps=int(reps),
                                                           confidence_interval_size=float(confidence))
    p, ci = points["x"], intervals["x"]
    return {"n_seeds": n, "iqm": float(p[0]), "iqm_lo": float(ci[0, 0]), "iqm_hi": float(ci[1, 0]),
            "mean": float(p[1]), "mean_lo": float(ci[0, 1]), "mean_hi": float(ci[1, 1])}


def _baseline_value(ctrl: str, case: str, metric: str, variant: str, baselines: Optional[BaselineScores],
                    variant_baselines: Optional[Mapping[str, BaselineScores]]) -> Optional[float]:
    for source in ((variant_baselines or {}).get(variant), baselines):
        if source and ctrl in source and metric in (source[ctrl].get(case) or {}):
            v = source[ctrl][case][metric]
            return float("nan") if v is None else float(v)
    return None


def _controllers(baselines: Optional[BaselineScores], variant_baselines: Optional[Mapping[str, BaselineScores]]) -> list[str]:
    names = list(baselines or {}) + [c for vb in (variant_baselines or {}).values() for c in vb]
    order = {c: i for i, c in enumerate(BASELINES)}
    return sorted(dict.fromkeys(names), key=lambda c: (order.get(c, len(order)), names.index(c)))


def stats_table(scores: Scores, baselines: Optional[BaselineScores] = None, *,
                variant_baselines: Optional[Mapping[str, BaselineScores]] = None, reps: int = DEFAULT_REPS,
                seed: int = DEFAULT_SEED, confidence: float = CONFIDENCE):
    """One row per (variant, case, metric): IQM and mean over seeds with intervals, then the baselines.

    Parameters
    ----------
    scores : mapping
        ``{variant: {case: {metric: [value per seed]}}}``, each value the seed's mean over the
        case's evaluation episodes, in the metric's unit (:func:`unit`). NaN or None (a metric
        undefined for that seed, e.g. a rise time never reached) is left out and counted in
        ``n_undefined``.
    baselines : mapping, optional
        ``{controller: {case: {metric: value}}}``, one value each (deterministic controllers on
        the same episodes), used for every variant.
    variant_baselines : mapping, optional
        ``{variant: {controller: {case: {metric: value}}}}``: a variant's own baselines (scored on
        that variant's episodes); they take precedence over ``baselines``.
    reps, seed, confidence
        As :func:`interval_estimates`; every row uses the same seed, so a row does not depend on
        the others.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`STAT_COLUMNS` (``unit``: SI unit; ``better``: "lower" or "higher"), then one
        column per baseline controller (NaN where it has no value). Rows whose metric has no
        finite value for any seed keep ``n_seeds`` = 0 and NaN estimates.
    """
    import pandas as pd

    ctrls = _controllers(baselines, variant_baselines)
    rows = []
    for variant, cases in scores.items():
        for case, per_metric in cases.items():
            for metric, values in per_metric.items():
                finite = _finite(values)
                row: dict[str, Any] = {"variant": variant, "case": case, "metric": metric, "unit": unit(metric),
                                       "better": "lower" if lower_is_better(metric) else "higher",
                                       "n_undefined": len(values) - finite.size}
                if finite.size:
                    row.update(interval_estimates(finite, reps, seed, confidence))
                else:
                    row.update({k: float("nan") for k in STAT_COLUMNS[7:]}, n_seeds=0)
                for c in ctrls:
                    v = _baseline_value(c, case, metric, variant, baselines, variant_baselines)
                    row[c] = float("nan") if v is None else v
                rows.append(row)
    return pd.DataFrame(rows, columns=STAT_COLUMNS + ctrls)


def _fmt(x: Any, digits: int = 4) -> str:
    return "—" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}g}"


def _estimate(row: Mapping[str, Any], key: str, digits: int) -> str:
    s = _fmt(row[key], digits)
    if s != "—" and math.isfinite(float(row[f"{key}_lo"])):
        s += f" [{_fmt(row[f'{key}_lo'], digits)}, {_fmt(row[f'{key}_hi'], digits)}]"
    return s


def stats_markdown(table, title: str = "Multi-seed statistics", notes: Sequence[str] = (), digits: int = 4,
                   reps: int = DEFAULT_REPS, seed: int = DEFAULT_SEED, confidence: float = CONFIDENCE) -> str:
    """Markdown of a :func:`stats_table`: estimates with their intervals, baselines beside.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`stats_table` (or the CSV of one read back with pandas).
    notes : sequence of str
        Extra bullet lines under the table.
    digits : int
        Significant digits of every number.
    reps, seed, confidence
        The values the table was computed with (stated in the notes).
    """
    ctrls = [c for c in table.columns if c not in STAT_COLUMNS]
    head = ["Variant", "Case", "Metric", "n", "IQM [95 % CI]", "Mean [95 % CI]"] + [c.upper() for c in ctrls]
    pct = f"{100 * confidence:g} %"
    head[4:6] = [f"IQM [{pct} CI]", f"Mean [{pct} CI]"]
    lines = [f"**{title}**", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in table.iterrows():
        arrow = "↓" if r["better"] == "lower" else "↑"
        label = METRIC_LABELS.get(r["metric"], r["metric"])
        n = f"{int(r['n_seeds'])}" + (f" (+{int(r['n_undefined'])} undefined)" if int(r["n_undefined"]) else "")
        cells = [str(r["variant"]), str(r["case"]), f"{label} {arrow}", n, _estimate(r, "iqm", digits),
                 _estimate(r, "mean", digits)] + [_fmt(r[c], digits) for c in ctrls]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"- Per seed, a score is the run's mean over the case's evaluation episodes; IQM is the 25 % "
                  "trimmed mean over seeds (with fewer than 4 seeds nothing is trimmed and it equals the mean). "
                  f"Brackets: {pct} stratified-bootstrap percentile intervals (rliable, {int(reps)} "
                  f"resamples, numpy seed {int(seed)}); none with a single seed, and with 2-3 seeds close to "
                  "the range of the seeds' values.",
              "- ↓ lower is better (errors, times), ↑ higher is better (episode reward)."]
    if ctrls:
        lines.append(f"- {', '.join(c.upper() for c in ctrls)}: deterministic baselines scored by the evaluation "
                     "harness on the same episodes (same case seed, same noise): one value each.")
    lines += [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def _write(path: Path, write: Callable[[Path], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    tmp.replace(path)


def save_stats(table, out_dir: Path, stem: str = "seed_stats", markdown: Optional[str] = None) -> list[Path]:
    """Write ``<stem>.csv`` (the table; NaN as an empty field) and ``<stem>.md`` into ``out_dir``.

    ``markdown`` defaults to :func:`stats_markdown` of the table. Returns the two paths.
    """
    out_dir = Path(out_dir)
    csv, md = out_dir / f"{stem}.csv", out_dir / f"{stem}.md"
    _write(csv, lambda p: table.to_csv(p, index=False))
    text = markdown if markdown is not None else stats_markdown(table)
    _write(md, lambda p: p.write_text(text))
    return [csv, md]


def _tau_grid(values: np.ndarray, n: int) -> tuple[np.ndarray, bool]:
    lo, hi = float(np.min(values)), float(np.max(values))
    if lo > 0 and hi / lo > 10:  # a decade apart (a learner's 0.003 N, feed-forward's 0.05 N): log axis
        return np.geomspace(lo / 1.2, hi * 1.2, n), True
    pad = 0.05 * (hi - lo) if hi > lo else max(0.1 * abs(hi), 1e-12)
    return np.linspace(lo - pad, hi + pad, n), False


def performance_profiles(scores: Scores, out_dir: Path, stem: str = "performance_profile",
                         baselines: Optional[BaselineScores] = None, *,
                         variant_baselines: Optional[Mapping[str, BaselineScores]] = None,
                         metrics: Sequence[str] = PROFILE_METRICS, reps: int = DEFAULT_REPS,
                         seed: int = DEFAULT_SEED, confidence: float = CONFIDENCE, n_tau: int = 201) -> list[Path]:
    """Performance profiles (rliable score distributions) over seeds, one panel per (case, metric).

    For a lower-is-better metric the curve at threshold tau is the fraction of a variant's runs
    whose score is <= tau (for ``episode_reward``, >= tau), with its stratified-bootstrap band
    (``rliable.library.create_performance_profile``, ``reps`` resamples, numpy seed ``seed``).
    Baselines are dashed vertical lines at their single value.

    Parameters
    ----------
    scores, baselines, variant_baselines
        As :func:`stats_table`.
    out_dir : Path
        Folder of ``<stem>.png`` and ``<stem>.pdf``.
    metrics : sequence of str
        Metrics drawn, where a case has them (default: tension MAE and section MAE, in N).
    n_tau : int
        Thresholds per panel (linear, or logarithmic where the values span over 10x).

    Returns
    -------
    list of Path
        The PNG and PDF, or ``[]`` where no variant has a finite score of those metrics.
    """
    from r2r_toolkit.reporting.figures import COLORS, _plt, _save

    library, _ = _rliable()

    panels = []
    for case in dict.fromkeys(c for cases in scores.values() for c in cases):
        for metric in metrics:
            arrays = {v: _finite(cases[case][metric]) for v, cases in scores.items()
                      if case in cases and metric in cases[case]}
            arrays = {v: a[:, None] for v, a in arrays.items() if a.size}
            if arrays:
                panels.append((case, metric, arrays))
    if not panels:
        return []
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.0), squeeze=False)
    palette = ["tab:blue", "tab:red", "tab:brown", "tab:olive", "tab:pink", "navy", "darkgoldenrod", "black"]
    for ax, (case, metric, arrays) in zip(axes[0], panels, strict=True):
        lower, u = lower_is_better(metric), unit(metric)
        base = {}
        for ctrl in _controllers(baselines, variant_baselines):
            for v in arrays:
                val = _baseline_value(ctrl, case, metric, v, baselines, variant_baselines)
                if val is not None and math.isfinite(val):
                    base.setdefault((ctrl, round(val, 12)), val)
        values = np.concatenate([a.ravel() for a in arrays.values()] + [np.asarray(list(base.values()), float)])
        taus, log = _tau_grid(values, n_tau)

        def profile(x: np.ndarray, t: np.ndarray, lower: bool = lower) -> np.ndarray:
            flat = np.asarray(x, float).reshape(-1, 1)
            return ((flat <= t[None, :]) if lower else (flat >= t[None, :])).mean(axis=0)

        with seeded(seed):
            prof, cis = library.create_performance_profile(arrays, taus, custom_profile_func=profile, reps=int(reps),
                                                           confidence_interval_size=float(confidence))
        for i, (v, a) in enumerate(arrays.items()):
            color = palette[i % len(palette)]
            ax.plot(taus, prof[v], color=color, lw=2, drawstyle="steps-post", label=f"{v} (n={a.shape[0]})")
            ax.fill_between(taus, cis[v][0], cis[v][1], color=color, alpha=0.18, step="post")
        for (ctrl, _), val in base.items():
            ax.axvline(val, ls="--", lw=1.2, color=COLORS.get(ctrl, "k"), label=f"{ctrl.upper()} {val:.3g} {u}")
        if log:
            from matplotlib import ticker

            ax.set_xscale("log")
            decades = math.log10(taus[-1] / taus[0])
            ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0) if decades <= 2 else (1.0,)))
            ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(ticker.NullFormatter())
        name = SHORT_NAMES.get(metric, metric.replace("_", " "))
        ax.set_xlabel(f"τ, {name} threshold ({u})")
        ax.set_ylabel(f"fraction of runs with {name} {'≤' if lower else '≥'} τ")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"case {case}: {name} over seeds", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    return _save(fig, Path(out_dir), stem)


# --------------------------------------------------------------------------- scores of run folders


def case_metrics(run: TrainingRun, case: str, model: str = "best") -> Optional[dict[str, dict]]:
    """A run's scores on one test case.

    Parameters
    ----------
    run : TrainingRun
        A training run folder (:func:`r2r_toolkit.reporting.runs.load_training_run`).
    case : str
        A ``conf/case`` name.
    model : {"best", "last"}
        The run's model (its final evaluation scores both where ``final_eval.models`` asked).

    Returns
    -------
    dict or None
        ``{metric: {"mean": value, "std": value}}``, each the mean (and population std) over the
        case's evaluation episodes in the metric's unit (:func:`unit`), from the harness's
        ``final_eval/<case>/metrics.json`` (its ``sac`` entry: the learned policy), else the
        summary in ``final_scores.json``; None where the run has neither.
    """
    f = Path(run.path) / "final_eval" / case / "metrics.json"
    if f.is_file():
        d = read_metrics(f)
        if d:
            own = getattr(run, "model_label", "sac") + ("" if model == "best" else "_last")
            found = next((d[e] for e in (own, *MODEL_ENTRIES[model]) if e in d), None)
            if model != "best" or found is not None:
                return found
            return next(iter(d.values()))
    if model != "best":
        return None
    return run.scores.get(case)


#: the harness's labels of each model of a run in its final evaluation (training/scoring.py:
#: ``Learner.model_label``, ``sac`` for the SAC learners, ``marl`` for the multi-agent ones), looked for
#: after the run's own label (:attr:`TrainingRun.model_label`)
MODEL_ENTRIES = {"best": ("sac", "marl", "ppo"), "last": ("sac_last", "marl_last", "ppo_last")}
#: the suffix of a group's name for its runs' last models
LAST_SUFFIX = ", last model"


def run_cases(run: TrainingRun) -> list[str]:
    """The test cases a run was scored on (``final_eval/<case>/`` folders, then ``final_scores.json``)."""
    fe = Path(run.path) / "final_eval"
    found = sorted(p.parent.name for p in fe.glob("*/metrics.json")) if fe.is_dir() else []
    return list(dict.fromkeys(found + [c for c, s in run.scores.items() if s]))


def group_runs(runs: Sequence[TrainingRun], label: Optional[Callable[[TrainingRun], Optional[str]]] = None,
               min_seeds: int = 1) -> dict[str, list[TrainingRun]]:
    """Scored runs grouped into variants.

    Parameters
    ----------
    runs : sequence of TrainingRun
        Runs; those scored on no case are left out.
    label : callable, optional
        The run's group name, or None to leave it out; default its ablation variant, else its
        (learner, curriculum) group (:attr:`TrainingRun.group`).
    min_seeds : int
        Fewest runs a group needs to be kept.

    Returns
    -------
    dict
        ``{name: [runs sorted by seed]}``, in the order of each group's first run.
    """
    label = label or (lambda r: r.variant or r.group)
    groups: dict[str, list[TrainingRun]] = {}
    for r in runs:
        name = label(r)
        if name is not None and run_cases(r):
            groups.setdefault(name, []).append(r)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in groups.items() if len(v) >= min_seeds}


def default_metrics(cases: Sequence[str]) -> list[str]:
    """``case:metric`` of every case: :data:`CASE_METRICS` or :data:`OTHER_CASE_METRICS`."""
    return [f"{c}:{m}" for c in cases for m in CASE_METRICS.get(c, OTHER_CASE_METRICS)]


def seed_scores(groups: Mapping[str, Sequence[TrainingRun]], metrics: Optional[Sequence[str]] = None,
                models: Sequence[str] = ("best", "last")) -> dict:
    """Per-seed scores of grouped runs, the input of :func:`stats_table`.

    Parameters
    ----------
    groups : mapping
        ``{name: runs}`` as :func:`group_runs`.
    metrics : sequence of str, optional
        ``case:metric`` entries; default :func:`default_metrics` of the cases the runs were
        scored on. A case no run of a group has is skipped for that group.

    Returns
    -------
    dict
        ``{name: {case: {metric: [value per seed]}}}`` (:data:`Scores`), each value the seed's
        mean over the case's episodes in the metric's unit; NaN where a seed has no value (left
        out and counted as undefined by :func:`stats_table`). Metrics no run of a group reports
        are left out; those every run reports as undefined (null) are kept.
    """
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for name, rs in groups.items():
        cases = list(dict.fromkeys(c for r in rs for c in run_cases(r)))
        wanted = [m.split(":", 1) for m in (metrics or default_metrics(cases))]
        for model in models:
            per_run = [{c: case_metrics(r, c, model) or {} for c in cases} for r in rs]
            if model != "best" and not all(any(pr.values()) for pr in per_run):
                continue  # a group's last models only where every run was scored with its last model
            key = name if model == "best" else name + LAST_SUFFIX
            for case, metric in wanted:
                if case not in cases:
                    continue
                found = [pr.get(case, {}).get(metric) for pr in per_run]
                vals = [float("nan") if m is None or m.get("mean") is None else float(m["mean"]) for m in found]
                if any(m is not None for m in found):  # undefined for every seed: still a row (n = 0)
                    out.setdefault(key, {}).setdefault(case, {})[metric] = vals
    return out


def with_model_groups(groups: Mapping[str, Sequence[TrainingRun]], scores: Mapping[str, Any]) -> dict:
    """``groups`` with each ``<name>, last model`` key of ``scores`` mapped to its group's runs."""
    out = {k: v for k, v in groups.items() if k in scores}
    for k in scores:
        if k.endswith(LAST_SUFFIX) and k[:-len(LAST_SUFFIX)] in groups:
            out[k] = groups[k[:-len(LAST_SUFFIX)]]
    return out


# --------------------------------------------------------------------------- baselines on the same episodes


def episode_key(config: Path) -> Optional[str]:
    """Fingerprint of the episodes an evaluation ran.

    Parameters
    ----------
    config : Path
        An evaluation's ``config.yaml`` (a run's ``final_eval/<case>/config.yaml``, or an
        ``r2r eval`` folder's).

    Returns
    -------
    str or None
        SHA-1 hex digest of its plant, task and case (the case's seed, episode count, reference
        and noise; not its description or paper numbers): two evaluations with the same digest
        ran the same episodes with the same noise. None where ``config`` can't be read.
    """
    from omegaconf import OmegaConf

    try:
        node = OmegaConf.load(config)
        d = {k: OmegaConf.to_container(node[k], resolve=True) for k in ("plant", "task", "case")}
    except Exception:  # missing file or key, unresolvable interpolation: no fingerprint
        return None
    for k in ("description", "paper"):
        d["case"].pop(k, None)
    return hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


def score_baselines(config: Path, controllers: Sequence[str], out_dir: Path) -> dict[str, dict]:
    """Score baseline controllers with the evaluation harness on the episodes of a run.

    Parameters
    ----------
    config : Path
        A run's ``final_eval/<case>/config.yaml`` (its plant, task and case: the case's seed and
        episode count, hence the same noise as the run's scoring).
    controllers : sequence of str
        ``conf/controller`` names (e.g. :data:`BASELINES`).
    out_dir : Path
        Folder of the harness's result files (``metrics.json``, ``config.yaml``, ...).

    Returns
    -------
    dict
        ``{controller: {metric: {"mean", "std", "n"}}}`` over the episodes, in SI units.
    """
    from omegaconf import OmegaConf

    from r2r_toolkit.evaluation import evaluate
    from r2r_toolkit.evaluation.results import write_results

    node = OmegaConf.load(config)
    root = OmegaConf.create({"plant": node.plant, "task": node.task, "case": node.case, "checkpoint": None,
                             "controllers": list(controllers), "figures": False})
    ev = evaluate(root, names=list(controllers))
    write_results(ev, out_dir, OmegaConf.to_yaml(root, resolve=True))
    return {c: ev.summary[c] for c in controllers}


def _number(v: Any) -> Optional[float]:
    """A finite float, or None (undefined: JSON's null, or NaN from a fresh evaluation)."""
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _eval_key(ev: EvalRun) -> Optional[str]:
    cfg = Path(ev.path) / "config.yaml"
    return episode_key(cfg) if cfg.is_file() else None


def group_baselines(groups: Mapping[str, Sequence[TrainingRun]], controllers: Sequence[str] = BASELINES,
                    out_dir: Optional[Path] = None, evals: Sequence[EvalRun] = (), evaluate_missing: bool = True,
                    metrics: Optional[Sequence[str]] = None) -> tuple[dict[str, dict], list[str]]:
    """The baselines of every group, on the episodes its runs were scored on.

    For each group and case, the runs' ``final_eval/<case>/config.yaml`` fingerprint
    (:func:`episode_key`) picks the baselines' values: from an evaluation folder in ``evals`` or
    ``out_dir/<case>_<fingerprint>`` run on the same episodes, else (``evaluate_missing``) scored
    now with the harness into that folder (once per fingerprint). Runs without that file (older
    runs) take the newest of ``evals`` for the case, noted as assumed rather than checked.

    Returns
    -------
    (dict, list of str)
        ``{group: {controller: {case: {metric: value}}}}`` (``variant_baselines`` of
        :func:`stats_table`) and notes on what was assumed, missing or failed.
    """
    out: dict[str, dict] = {}
    notes: list[str] = []
    cache: dict[str, dict[str, dict]] = {}
    eval_keys = [(ev, _eval_key(ev)) for ev in evals]
    wanted = set(metrics) if metrics else None
    wanted_cases = None if wanted is None else {m.split(":", 1)[0] for m in wanted}
    for name, rs in groups.items():
        for case in dict.fromkeys(c for r in rs for c in run_cases(r)):
            if wanted_cases is not None and case not in wanted_cases:
                continue
            cfgs = [Path(r.path) / "final_eval" / case / "config.yaml" for r in rs if case in run_cases(r)]
            keys = {episode_key(c) if c.is_file() else None for c in cfgs}
            found: dict[str, dict] = {}
            if keys == {None}:
                for ev in reversed(evals):
                    if ev.case == case:
                        got = [c for c in controllers if c in ev.metrics and c not in found]
                        found.update({c: ev.metrics[c] for c in got})
                        if got:
                            notes.append(f"case {case}: {', '.join(c.upper() for c in got)} from {ev.path} (the runs "
                                         "record no episode set: the same episodes are assumed, not checked)")
                if not found:
                    notes.append(f"{name}, case {case}: no baselines (the runs record no episode set, "
                                 "final_eval/<case>/config.yaml, and no evaluation folder scored the case)")
            elif len(keys) > 1:
                notes.append(f"{name}, case {case}: its seeds were not all scored on one recorded episode set "
                             "(final_eval/<case>/config.yaml); no baselines")
                continue
            else:
                (key,) = keys
                if key not in cache:
                    cache[key] = {}
                    own = Path(rs[0].path) / "final_eval" / case / "metrics.json"
                    if own.is_file():  # baselines scored in the runs' own final evaluation (the same episodes)
                        prev = read_metrics(own) or {}
                        cache[key].update({c: prev[c] for c in controllers if c in prev})
                    for ev, k in eval_keys:
                        if k == key:
                            cache[key].update({c: ev.metrics[c] for c in controllers
                                               if c in ev.metrics and c not in cache[key]})
                    folder = None if out_dir is None else Path(out_dir) / f"{case}_{key[:10]}"
                    if folder is not None and (folder / "metrics.json").is_file():
                        prev = read_metrics(folder / "metrics.json")
                        cache[key].update({c: prev[c] for c in controllers if c in prev and c not in cache[key]})
                    missing = [c for c in controllers if c not in cache[key]]
                    if missing and evaluate_missing and folder is not None:
                        try:
                            cache[key].update(score_baselines(next(c for c in cfgs if c.is_file()), controllers, folder))
                        except Exception as err:  # one failed baseline does not sink the summary
                            notes.append(f"case {case}: baselines {', '.join(missing)} could not be scored "
                                         f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})")
                found = cache[key]
            absent = [c for c in controllers if c not in found]
            if absent and keys != {None}:
                notes.append(f"{name}, case {case}: no {', '.join(c.upper() for c in absent)} on the same episodes")
            for c, per_metric in found.items():
                vals = {m: _number(s.get("mean")) for m, s in per_metric.items()
                        if wanted is None or f"{case}:{m}" in wanted}
                out.setdefault(name, {}).setdefault(c, {})[case] = vals
    return out, list(dict.fromkeys(notes))


# --------------------------------------------------------------------------- one call for a report section


@dataclass
class SeedReport:
    """What :func:`seed_report` wrote: the table, its Markdown and files, and its figure."""

    table: Any  # pandas.DataFrame of stats_table
    markdown: str
    files: list[Path] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)  # the profile's PNG and PDF ([] where none)
    notes: list[str] = field(default_factory=list)


def seed_report(groups: Mapping[str, Sequence[TrainingRun]], table_dir: Path, figure_dir: Path,
                stem: str = "seed_stats", figure_stem: str = "performance_profile",
                title: str = "Multi-seed statistics (rliable)", metrics: Optional[Sequence[str]] = None,
                baselines: Sequence[str] = BASELINES, baseline_dir: Optional[Path] = None,
                evals: Sequence[EvalRun] = (), evaluate_missing: bool = True, reps: int = DEFAULT_REPS,
                seed: int = DEFAULT_SEED, notes: Sequence[str] = ()) -> Optional[SeedReport]:
    """The multi-seed section of a report: table, Markdown and performance profile.

    Parameters
    ----------
    groups : mapping
        ``{name: runs}`` as :func:`group_runs`.
    table_dir, figure_dir : Path
        Folders of ``<stem>.md`` and ``<stem>.csv`` (:func:`save_stats`; the Markdown file links
        the figure) and of ``<figure_stem>.png`` and ``.pdf`` (:func:`performance_profiles`).
    title : str
        Heading of the table.
    metrics : sequence of str, optional
        ``case:metric`` entries (:func:`seed_scores`).
    baselines : sequence of str
        Controllers scored beside the groups (:func:`group_baselines`).
    baseline_dir : Path, optional
        Where the harness writes the baselines it scores (reused on the next call).
    evals : sequence of EvalRun
        Evaluation folders already at hand (reused where they ran the same episodes).
    evaluate_missing : bool
        Score the missing baselines with the harness.
    reps, seed : int
        Bootstrap resamples and numpy seed (:func:`interval_estimates`).
    notes : sequence of str
        Extra lines under the table.

    Returns
    -------
    SeedReport or None
        None where no group has a score.
    """
    scores = seed_scores(groups, metrics)
    if not scores:
        return None
    vb, bnotes = group_baselines(with_model_groups(groups, scores), baselines, baseline_dir, evals,
                                 evaluate_missing, metrics or [f"{c}:{m}" for s in scores.values()
                                                               for c, ms in s.items() for m in ms])
    table = stats_table(scores, variant_baselines=vb, reps=reps, seed=seed)
    seeds = [f"{k}: seeds {[r.seed for r in groups[k]]}" for k in scores if k in groups]
    all_notes = [*notes, "; ".join(seeds), *bnotes]
    md = stats_markdown(table, title, all_notes, reps=reps, seed=seed)
    figs = performance_profiles(scores, Path(figure_dir), figure_stem, variant_baselines=vb, reps=reps, seed=seed)
    text = md
    if figs:
        rel = os.path.relpath(figs[0], Path(table_dir))
        text += f"\nPerformance profiles (fraction of runs with the error <= tau, bootstrap bands): ![]({rel})\n"
    files = save_stats(table, Path(table_dir), stem, text)
    return SeedReport(table, md, files, figs, all_notes)
