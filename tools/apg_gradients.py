"""Step an ``algo=apg`` trainer and print each iteration's training return and gradient norm.

    python tools/apg_gradients.py [--iterations 12] [train overrides, e.g. seed=7 curriculum=three_phase_line_dr algo.bptt_window=50]

The instrument behind docs/apg.md, "Line randomisation: the gradient explodes": where the
back-propagated gradient grows without bound, its norm shows it iteration by iteration, while the
batch's return (printed beside it) says whether the policy itself diverged. With
``algo.state_grad_clip`` it also prints the largest per-episode state gradient met and the share of
(episode, step) pairs clipped (``algo.state_grad_clip=1e30`` measures without clipping), and with ``algo.backtracking`` the share
of each Adam step that was kept (0: undone). Writes nothing.
"""

from __future__ import annotations

import argparse
import math


def quiet_trainer(overrides: list[str]):
    """The ``r2r train algo=apg <overrides>`` trainer, one torch thread, writing and printing nothing."""
    import torch

    from r2r_toolkit.config import compose
    from r2r_toolkit.training.apg.run import trainer_from_cfg, validate

    torch.set_num_threads(1)
    cfg = compose("train", ["algo=apg", *overrides])
    validate(cfg)
    tr = trainer_from_cfg(cfg, None)
    tr.verbose = 0
    return tr


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=12, help="iterations to step (default 12)")
    p.add_argument("overrides", nargs="*", help="r2r train overrides (algo=apg is implied)")
    a = p.parse_args()
    tr = quiet_trainer(a.overrides)
    clip = tr.s.state_grad_clip is not None
    back = tr.s.backtracking > 0
    head = ("  largest state gradient  clipped" if clip else "") + ("  step kept" if back else "")
    print(f"iteration  train mean return  gradient norm  episodes ended at a limit{head}")
    for i in range(a.iterations):
        s = tr.iteration()
        g = s["grad_norm"]
        extra = f"  {s['state_grad_max_norm']:>22.4g}  {s['state_grad_clipped_fraction']:>7.2%}" if clip else ""
        if back:
            kept = s["step_fraction"]
            extra += f"  {kept:>9.4g}" if kept is not None else "  (skipped)"
        print(f"{i:>9}  {s['train_mean_return']:>17.2f}  {g if math.isfinite(g) else float('inf'):>13.4g}  "
              f"{s['ended_at_limit']:>25}{extra}")
    print(f"updates skipped (non-finite gradient): {tr.skipped}")
    if back:
        print(f"steps undone by backtracking: {tr.undone}")


if __name__ == "__main__":
    main()
