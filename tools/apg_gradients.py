"""Step an ``algo=apg`` trainer and print each iteration's training return and gradient norm.

    python tools/apg_gradients.py [--iterations 12] [train overrides, e.g. seed=7 curriculum=three_phase_line_dr algo.bptt_window=50]

The instrument behind docs/apg.md, "Line randomisation: the gradient explodes": where the
back-propagated gradient grows without bound, its norm shows it iteration by iteration, while the
batch's return (printed beside it) says whether the policy itself diverged. Writes nothing.
"""

from __future__ import annotations

import argparse
import math


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=12, help="iterations to step (default 12)")
    p.add_argument("overrides", nargs="*", help="r2r train overrides (algo=apg is implied)")
    a = p.parse_args()
    import torch

    from r2r_toolkit.config import compose
    from r2r_toolkit.training.apg.run import trainer_from_cfg, validate

    torch.set_num_threads(1)
    cfg = compose("train", ["algo=apg", *a.overrides])
    validate(cfg)
    tr = trainer_from_cfg(cfg, None)
    tr.verbose = 0
    print("iteration  train mean return  gradient norm  episodes ended at a limit")
    for i in range(a.iterations):
        s = tr.iteration()
        g = s["grad_norm"]
        print(f"{i:>9}  {s['train_mean_return']:>17.2f}  {g if math.isfinite(g) else float('inf'):>13.4g}  {s['ended_at_limit']:>5}")
    print(f"updates skipped (non-finite gradient): {tr.skipped}")


if __name__ == "__main__":
    main()
