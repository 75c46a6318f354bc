"""Each run's model on the mismatch and disturbance cases against the tuned LQR of the same final evaluation.

    python tools/mismatch_scores.py <run dir> [<run dir> ...] [--model last|best]

Reads ``<run>/final_scores.json`` (``r2r train ... final_eval.cases=[nominal,step,mismatch_*,
load_disturbance]``) and prints one markdown row per run: the nominal tension MAE and reward, the
step's section-2 MAE, line MAE and reward, then on the cases other than nominal and step how many
have the stepped section's MAE and the line MAE at or below the LQR's, and by how much the line MAE
is above it where it is. A last row gives the baselines of the first run's final evaluation
(identical episodes for every controller). Item 4 of "learning you can trust" is these two counts.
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
    a = p.parse_args()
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


if __name__ == "__main__":
    main()
