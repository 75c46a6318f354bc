"""Each run's model on the mismatch and disturbance cases against the tuned LQR of the same final evaluation.

    python tools/mismatch_scores.py <run dir> [<run dir> ...] [--model last|best] [--intervals]

Reads ``<run>/final_scores.json`` (``r2r train ... final_eval.cases=[nominal,step,mismatch_*,
load_disturbance]``) and prints one markdown row per run: the nominal tension MAE and reward, the
step's section-2 MAE, line MAE and reward, then on the cases other than nominal and step how many
have the stepped section's MAE and the line MAE at or below the LQR's, and by how much the line MAE
is above it where it is. A last row gives the baselines of the first run's final evaluation
(identical episodes for every controller). Item 4 of "learning you can trust" is these two counts.

``--intervals`` adds a table over the runs (seeds), one row per case and metric (the stepped
section's MAE, the line MAE): the IQM and its 95 % stratified-bootstrap interval
(:func:`r2r_toolkit.reporting.stats.interval_estimates`), the LQR's value, the IQM against it in
percent, whether the whole interval lies at or below it, and how many runs do.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAIN = ("nominal", "step")


def _cell(d: dict, key: str) -> float:
    return float(d[key]["mean"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--model", default="last", choices=("last", "best"))
    p.add_argument("--intervals", action="store_true", help="add the IQM table over the runs, with 95 %% intervals")
    a = p.parse_args()
    per_run: list[tuple[dict, dict]] = []
    print("| Run | nominal MAE (N) / reward | step section-2 MAE / line MAE (N) / reward | other cases: "
          "section 2 at or below the LQR | line MAE at or below the LQR | line MAE above it |")
    print("|---|---|---|---|---|---|")
    first = None
    for run in a.runs:
        path = run / "final_scores.json"
        if not path.exists():
            raise SystemExit(f"{path}: no final scores (the run has not finished its final evaluation)")
        fs = json.loads(path.read_text())
        first = first or fs
        missing = [c for c in MAIN if c not in fs]
        if missing:
            raise SystemExit(f"{path}: no {missing[0]} case in final_eval.cases")
        m = {c: fs[c]["models"][a.model]["summary"] for c in fs}
        lqr = {c: fs[c]["baselines"]["lqr"] for c in fs}
        per_run.append((m, lqr))
        others = [c for c in fs if c not in MAIN]
        s2 = sum(_cell(m[c], "tension_mae_s2") <= _cell(lqr[c], "tension_mae_s2") for c in others
                 if "tension_mae_s2" in m[c])
        above = [c for c in others if _cell(m[c], "tension_mae") > _cell(lqr[c], "tension_mae")]
        worse = ", ".join(f"{c.removeprefix('mismatch_')} "
                          f"{100 * (_cell(m[c], 'tension_mae') / _cell(lqr[c], 'tension_mae') - 1):+.2f} %" for c in above)
        print(f"| {run.name} | {_cell(m['nominal'], 'tension_mae'):.5f} / {_cell(m['nominal'], 'episode_reward'):.5f} | "
              f"{_cell(m['step'], 'step_mae'):.3f} / {_cell(m['step'], 'tension_mae'):.5f} / "
              f"{_cell(m['step'], 'episode_reward'):.1f} | {s2}/{len(others)} | {len(others) - len(above)}/{len(others)} | "
              f"{worse or '-'} |")
    for name, base in first["step"]["baselines"].items():
        nom, st = first["nominal"]["baselines"][name], base
        print(f"| {name} (same episodes) | {_cell(nom, 'tension_mae'):.5f} / {_cell(nom, 'episode_reward'):.5f} | "
              f"{_cell(st, 'step_mae'):.3f} / {_cell(st, 'tension_mae'):.5f} / {_cell(st, 'episode_reward'):.1f} | | | |")
    if a.intervals:
        _interval_table(per_run, a.model)


def _interval_table(per_run: list[tuple[dict, dict]], model: str) -> None:
    """IQM [95 % CI] over the runs of each case's section-2 and line MAE (N) against the LQR's."""
    from r2r_toolkit.reporting.stats import interval_estimates

    print(f"\n| Case | metric ({model} models, N) | IQM [95 % CI] over {len(per_run)} runs | LQR | IQM against the LQR "
          "| interval at or below the LQR | runs at or below the LQR |")
    print("|---|---|---|---|---|---|---|")
    for case in per_run[0][0]:
        for key, name in (("step_mae" if case == "step" else "tension_mae_s2", "section 2"), ("tension_mae", "line")):
            if not all(case in m and key in m[case] for m, _ in per_run):
                continue
            lqr_value = _cell(per_run[0][1][case], key)
            vals = [_cell(m[case], key) for m, _ in per_run]
            est = interval_estimates(vals)
            hi = est["iqm_hi"] if len(vals) > 1 else est["iqm"]
            print(f"| {case} | {name} | {est['iqm']:.5f} [{est['iqm_lo']:.5f}, {est['iqm_hi']:.5f}] | {lqr_value:.5f} | "
                  f"{100 * (est['iqm'] / lqr_value - 1):+.3f} % | {'yes' if hi <= lqr_value else 'no'} | "
                  f"{sum(v <= lqr_value for v in vals)}/{len(vals)} |")


if __name__ == "__main__":
    main()
