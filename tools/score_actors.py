"""Score saved actors beside the tuned LQR on test cases: every section's MAE, the line MAE, the reward.

    python tools/score_actors.py <run dir> [<run dir> ...] [--model last|best] [--cases nominal,step,...]

Each folder holds an actor ``.npz`` as ``r2r train`` or ``tools/mpc_teacher.py distill`` writes it
(``last_actor.npz`` / ``best_actor.npz``). Every controller runs the case's own episodes (its seeds,
its line, its noise), as ``r2r eval`` would, through ``tools/plan_track.scores``. A row gives the
sections' MAEs, the line MAE and its change against the LQR's, section 2's change, and the mean
episode reward. For runs that finished ``r2r train`` with the ten cases, ``tools/mismatch_scores.py``
reads the same numbers from ``final_scores.json`` without rolling anything out.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

#: the cases of item 4's table: the two test cases, the seven mismatch cases, the load disturbance
TEN_CASES = ("nominal,step,mismatch_ea_low,mismatch_ea_high,mismatch_fb_low,mismatch_fb_high,mismatch_j_low,"
             "mismatch_j_high,mismatch_per_roller,load_disturbance")


def main(argv: list[str] | None = None) -> None:
    from plan_track import scores, tuned_lqr

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
    from r2r_toolkit.controllers.learned import NumpyPolicyController

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="folders holding last_actor.npz / best_actor.npz")
    p.add_argument("--model", default="last", choices=("last", "best"), help="which actor (default last)")
    p.add_argument("--cases", default=TEN_CASES, help="comma-separated conf/case names (default: the ten)")
    a = p.parse_args(argv)
    print("| case | controller | section MAEs (N) | line MAE (N) (against the LQR) | section 2 against the LQR | "
          "episode reward |")
    print("|---|---|---|---|---|---|")
    for case in a.cases.split(","):
        cfg = compose("eval", [f"case={case}"])
        plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
        ctrls = {"lqr": tuned_lqr(cfg, plant, task)}
        for d in a.runs:
            ctrls[Path(d).name] = NumpyPolicyController(plant, task, d, model=a.model)
        res = scores(cfg, ctrls)
        base = res["lqr"][0]
        for name, (e, reward) in res.items():
            s2 = f"{100 * (e[1] / base[1] - 1):+.1f} %" if len(e) > 1 else "-"
            print(f"| {case} | {name} | " + " / ".join(f"{x:.4f}" for x in e)
                  + f" | {e.mean():.5f} ({100 * (e.mean() / base.mean() - 1):+.2f} %) | {s2} | {reward:.5g} |",
                  flush=True)


if __name__ == "__main__":
    main()
