"""The LQR family around the tuned one: one weight swept, section 2, line MAE and reward on each case.

    python tools/lqr_sweep.py [--weight q_tension] [--values 5000,10000,20000,40000,100000]
                              [--cases nominal,step,mismatch_ea_high,...]

Every other weight stays that of ``controller=lqr`` (conf/controller/lqr.yaml). Each value is
scored on each case's own episodes by the harness's metrics (``tools/plan_track.scores``), so the
row of the tuned weight is the tuned LQR's own numbers. It shows where the tuned LQR sits in its
family on a metric it was not tuned for (docs/apg.md, eighth round).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> None:
    from plan_track import scores, tuned_lqr_weights

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
    from r2r_toolkit.controllers.lqr import LQRController

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weight", default="q_tension", choices=("q_tension", "q_velocity", "r"),
                   help="the weight swept (default q_tension)")
    p.add_argument("--values", default="5000,10000,20000,40000,100000", help="comma-separated values")
    p.add_argument("--cases", default="nominal,step,mismatch_ea_high,mismatch_j_high,mismatch_per_roller",
                   help="comma-separated conf/case names")
    a = p.parse_args(argv)
    tuned = tuned_lqr_weights()
    values = [float(v) for v in a.values.split(",")]
    print(f"| case | {a.weight} | section 2 MAE (N) | line MAE (N) | episode reward |")
    print("|---|---|---|---|---|")
    for case in a.cases.split(","):
        cfg = compose("eval", [f"case={case}"])
        plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
        ctrls = {v: LQRController(plant, task, **{**tuned, a.weight: v}) for v in values}
        for v, (e, reward) in scores(cfg, ctrls).items():
            mark = " (tuned)" if v == tuned[a.weight] else ""
            s2 = f"{e[1]:.4f}" if len(e) > 1 else "-"
            print(f"| {case} | {v:g}{mark} | {s2} | {e.mean():.5f} | {reward:.6g} |", flush=True)


if __name__ == "__main__":
    main()
