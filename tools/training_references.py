"""How large were the reference steps a fast / residual SAC run trained on?

    python tools/training_references.py <run folder> [<run folder> ...]
    python tools/training_references.py --train "seed=87427" --train "seed=7 algo.total_timesteps=500000"

Replays each run's training reference draws (its seed, curriculum and schedule; no training:
r2r_toolkit/training/fast_sac/exposure.py) and prints, per run, how many training episodes carried a
reference step, how many of at least 10 N and 15 N, and the largest. The step test case
(conf/case/step.yaml) steps section 2 by 20 N (20 N -> 40 N). The replay assumes full-length
episodes; the last column says whether the run's diagnostics.csv confirms it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    from omegaconf import OmegaConf

    from r2r_toolkit.training.fast_sac.exposure import full_length_episodes, training_steps
    from r2r_toolkit.training.fast_sac.run import saved_with_defaults, trainer_from_cfg

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="*", help="fast / residual SAC run folders (their config.yaml)")
    p.add_argument("--train", action="append", default=[],
                   help="r2r train overrides (quoted, space-separated) of a run that need not exist")
    args = p.parse_args()
    from r2r_toolkit.config import compose

    print(f"{'run':<28} {'episodes':>8} {'steps':>6} {'>=10 N':>7} {'>=15 N':>7} {'largest (N)':>12} "
          f"{'in last phase >=15 N':>21}  full length")
    todo = [(r.name, r, saved_with_defaults(OmegaConf.load(r / "config.yaml"))) for r in args.runs]
    todo += [(o, None, compose("train", o.split())) for o in args.train]
    for name, run, cfg in todo:
        cfg.verbose = 0
        tr = trainer_from_cfg(cfg, None)
        if tr.E != 1:
            raise SystemExit(f"{run}: {tr.E} members; give one member's run folder")
        rows = training_steps(tr)
        size, last = rows[:, 2], rows[:, 1] == rows[:, 1].max()
        member = None if run is None else next((d for d in run.iterdir() if (d / "diagnostics.csv").is_file()), run)
        full = None if member is None else full_length_episodes(member, tr.spec.max_steps)
        print(f"{name:<28} {len(rows):>8} {int((size > 0).sum()):>6} {int((size >= 10).sum()):>7} "
              f"{int((size >= 15).sum()):>7} {size.max():>12.1f} {int((size[last] >= 15).sum()):>21}  "
              f"{'unknown' if full is None else ('yes' if full else 'NO: replay inexact')}")
    print("the step test case: a 20.0 N step (section 2, 20 N -> 40 N at t = 0.5 s)")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
