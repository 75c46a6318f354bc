"""Write evaluation results atomically: metrics.json, episodes.csv, trajectories.npz, table."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from r2r_toolkit.evaluation.harness import Evaluation, act_time_stats
from r2r_toolkit.evaluation.metrics import POOLED_KEYS, SECTION_KEYS, STEP_KEYS

UNITS = {"tension_mae": "N", "tension_rmse": "N", "velocity_mae": "m/s", "velocity_rmse": "m/s",
         "episode_reward": "-", "control_smoothness": "-", "step_mae": "N", "step_rmse": "N",
         "rise_time": "s", "settling_time": "s", "overshoot_pct": "%", "adjacent_max_deviation": "N",
         "adjacent_settling_time": "s", "steady_state_error": "N", "min_tension": "N", "max_tension": "N"}


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _clean(x.item())
    return x


def write_json(path: Path, data) -> None:
    """JSON with NaN written as null."""
    def w(tmp):
        with open(tmp, "w") as f:
            json.dump(_clean(data), f, indent=2)
    _atomic(Path(path), w)


def table_keys(ev: Evaluation) -> list[str]:
    return list(POOLED_KEYS) + (list(STEP_KEYS) if ev.stepped_section is not None else [])


def table_rows(ev: Evaluation) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the comparison table (mean ± std, then the paper's numbers)."""
    names = list(ev.summary)
    paper = ev.paper or {}
    paper_cols = [p for p in paper if p in names] + [p for p in paper if p not in names]
    header = ["metric", "unit"] + names + [f"paper {p.upper()}" for p in paper_cols]
    rows = []
    for k in table_keys(ev):
        row = [k, UNITS.get(k, "")]
        for n in names:
            m = ev.summary[n].get(k, {})
            row.append(f"{m.get('mean', float('nan')):.4g} ± {m.get('std', float('nan')):.2g}")
        for p in paper_cols:
            v = (paper.get(p) or {}).get(k)
            row.append("" if v is None else f"{v:.4g}")
        rows.append(row)
    return header, rows


def section_rows(ev: Evaluation) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-section table: one row per controller and section (means)."""
    n = next(iter(ev.trajectories.values())).T.shape[2]
    header = ["controller", "section"] + [f"{k} ({UNITS.get(k, '') or UNITS.get('tension_mae')})" for k in SECTION_KEYS]
    rows = []
    for name, summ in ev.summary.items():
        for i in range(1, n + 1):
            rows.append([name, str(i)] + [f"{summ.get(f'{k}_s{i}', {}).get('mean', float('nan')):.4g}"
                                          for k in SECTION_KEYS])
    return header, rows


def _aligned(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True))  # noqa: E731
    return [line(header), line(["-" * w for w in widths])] + [line(r) for r in rows]


def format_table(ev: Evaluation) -> str:
    """The comparison table, then the per-section one."""
    n_ep = next(iter(ev.trajectories.values())).n_episodes
    title = f"case {ev.case}: mean ± std over {n_ep} episodes"
    if ev.paper:
        title += " (paper columns: the paper's reported means)"
    elif ev.paper_omitted:
        title += f" (no paper columns: {ev.paper_omitted})"
    out = [title] + _aligned(*table_rows(ev))
    out += ["", f"per section (means over {n_ep} episodes; settling from the first reference change, "
                "steady-state error over the episode's last steps):"] + _aligned(*section_rows(ev))
    return "\n".join(out)


def write_results(ev: Evaluation, out_dir: Path, config_yaml: str | None = None) -> dict[str, Path]:
    """Write every result file into ``out_dir``; return their paths."""
    import pandas as pd

    out_dir = Path(out_dir)
    paths = {"metrics": out_dir / "metrics.json", "episodes": out_dir / "episodes.csv",
             "trajectories": out_dir / "trajectories.npz", "run": out_dir / "run.json",
             "table": out_dir / "table.csv", "sections": out_dir / "sections.csv"}
    write_json(paths["metrics"], {n: {k: {"mean": v["mean"], "std": v["std"]} for k, v in s.items()}
                                  for n, s in ev.summary.items()})
    rows = []
    for n, eps in ev.per_episode.items():
        seeds = ev.trajectories[n].seeds
        for e, m in enumerate(eps):
            rows.append({"controller": n, "episode": e, "seed": int(seeds[e]), **m})
    _atomic(paths["episodes"], lambda tmp: pd.DataFrame(rows).to_csv(tmp, index=False))
    header, trows = table_rows(ev)
    _atomic(paths["table"], lambda tmp: pd.DataFrame(trows, columns=header).to_csv(tmp, index=False))
    sheader, srows = section_rows(ev)
    _atomic(paths["sections"], lambda tmp: pd.DataFrame(srows, columns=sheader).to_csv(tmp, index=False))

    def wz(tmp):
        arrays = {f"{n}__{k}": v for n, tr in ev.trajectories.items() for k, v in tr.arrays().items()}
        with open(tmp, "wb") as f:
            np.savez_compressed(f, dt=next(iter(ev.trajectories.values())).dt, **arrays)
    _atomic(paths["trajectories"], wz)
    run = {"case": ev.case, "stepped_section": ev.stepped_section, "paper": ev.paper,
           "controllers": {n: {"stats": tr.stats[-1] if tr.stats else {}, **act_time_stats(tr),
                               "stats_per_episode": tr.stats}
                           for n, tr in ev.trajectories.items()}}
    write_json(paths["run"], run)
    if config_yaml is not None:
        _atomic(out_dir / "config.yaml", lambda tmp: Path(tmp).write_text(config_yaml))
    return paths
