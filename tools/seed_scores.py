"""Each seed's best and last models against the baselines scored in the same final evaluation.

    python tools/seed_scores.py <folder holding run folders> [--baselines lqr,pi,feedforward]

Reads every ``<run>/final_scores.json`` and ``<run>/<member>/final_scores.json`` under the folder and prints, per run and model,
nominal tension MAE, step section-2 MAE and both episode rewards, then how many seeds' models beat
each baseline on both cases (MAE lower on nominal and on the step) and in reward (higher on both).
These are the per-seed facts a multi-seed table's intervals summarise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

CELLS = (("nominal", "tension_mae"), ("step", "step_mae"), ("nominal", "episode_reward"), ("step", "episode_reward"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path)
    p.add_argument("--baselines", default="lqr,pi,feedforward", help="comma-separated baseline names")
    args = p.parse_args()
    files = sorted([*args.folder.glob("*/final_scores.json"), *args.folder.glob("*/*/final_scores.json")])
    if not files:
        raise SystemExit(f"{args.folder}: no <run>/final_scores.json or <run>/<member>/final_scores.json under it")
    names = [b for b in args.baselines.split(",") if b]
    print(f"{'run':<14} {'model':<5} {'nominal MAE (N)':>15} {'step MAE (N)':>13} {'nominal reward':>15} {'step reward':>12}")
    base, wins = None, {}
    for f in files:
        d = json.loads(f.read_text())
        if not all(c in d and "models" in d[c] for c in ("nominal", "step")):
            continue
        b = {n: [d[c]["baselines"][n][m]["mean"] for c, m in CELLS] for n in names if n in d["nominal"]["baselines"]}
        base = base or b
        for model in ("best", "last"):
            v = [d[c]["models"][model]["summary"][m]["mean"] for c, m in CELLS]
            run = f.parent.name if f.parent.parent == args.folder else f.parent.parent.name
            print(f"{run:<14} {model:<5} {v[0]:>15.4g} {v[1]:>13.4g} {v[2]:>15.6g} {v[3]:>12.5g}")
            for n, bv in b.items():
                w = wins.setdefault((model, n), [0, 0, 0])
                w[0] += v[0] < bv[0] and v[1] < bv[1]
                w[1] += v[2] > bv[2] and v[3] > bv[3]
                w[2] += 1
    for n, bv in (base or {}).items():
        print(f"{n:<14} {'':<5} {bv[0]:>15.4g} {bv[1]:>13.4g} {bv[2]:>15.6g} {bv[3]:>12.5g}")
    for (model, n), (mae, rew, tot) in sorted(wins.items()):
        print(f"{model} models below {n} in MAE on both cases: {mae} of {tot}; above it in reward on both: {rew} of {tot}")


if __name__ == "__main__":
    main()
