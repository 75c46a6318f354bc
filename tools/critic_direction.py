"""Does the critic's action gradient point uphill? An instrument for a fast / residual SAC run.

    python tools/critic_direction.py <run folder> [--eps 0.02] [--episodes 20]

Loads the run's latest checkpoint (its actor and critics) and rolls out, on the run's own
selection episodes (the same reference draws, steps and noise as its learning curve), the deployed
policy a0(s) and the policies a0(s) +- eps d(s), where d(s) = grad_a min_c Q_c(s, a) / |grad_a ...|
at a = a0(s) (learner action units; the line receives them through the run's base, if any). If the
critic's action gradient were right, stepping along it would raise the return and stepping against
it lower it: J(+eps) > J(0) > J(-eps). Prints the mean returns and the fraction of episodes in which
+eps beats 0. The actor's update follows exactly this gradient (plus the entropy term), so where
+eps loses, the update moves the policy downhill.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from r2r_toolkit.training.fast_sac.direction import direction_returns


def main() -> None:
    from omegaconf import OmegaConf

    from r2r_toolkit.training.fast_sac.run import saved_with_defaults, trainer_from_cfg

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a fast / residual SAC run folder (its config.yaml and checkpoints/)")
    p.add_argument("--eps", type=float, default=0.02, help="step along the unit gradient (learner action units)")
    p.add_argument("--episodes", type=int, default=None, help="selection episodes (default: the run's)")
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = saved_with_defaults(OmegaConf.load(args.run / "config.yaml"))
    if args.episodes:
        cfg.algo.selection_episodes = int(args.episodes)
    cfg.verbose = 0
    tr = trainer_from_cfg(cfg, args.run)
    if not tr.resume():
        raise SystemExit(f"error: {args.run}: no checkpoint (checkpoints/latest.json)")
    tr._set_phases()
    with tr.sac.deployed_actor():
        both = {e: direction_returns(tr, e) for e in (-args.eps, 0.0, args.eps)}
    j = {e: r[0] for e, r in both.items()}
    lj = {e: r[1] for e, r in both.items()}
    stepped = both[0.0][2]
    base = "lqr" if tr.base is not None else "feedforward"
    print(f"{args.run} at step {tr.t} (base {base}), {len(j[0.0])} selection episodes, eps {args.eps}")
    for e in (-args.eps, 0.0, args.eps):
        print(f"  J(a0 {e:+.3f} d) = {j[e].mean():.4f}")
    up = float(np.mean(j[args.eps] > j[0.0]))
    down = float(np.mean(j[-args.eps] > j[0.0]))
    print(f"  episodes where +eps beats a0: {up:.2f}; where -eps beats a0: {down:.2f}")
    uphill = (j[args.eps] - j[-args.eps]) > 0  # the first-order effect of stepping along the gradient
    for label, sel in (("without a reference step", ~stepped), ("with a reference step", stepped)):
        print(f"  uphill (J(+eps) > J(-eps)) in {int(uphill[sel].sum())} of {int(sel.sum())} episodes {label}")
    print("  per episode: step?, J(a0), J(+eps) - J(a0), J(-eps) - J(a0); then the same for the critic's reward (/ reward_scale)")
    for i in np.argsort(j[0.0]):
        print(f"    {'step' if stepped[i] else '    '} {j[0.0][i]:10.3f} {j[args.eps][i] - j[0.0][i]:+9.4f} {j[-args.eps][i] - j[0.0][i]:+9.4f}"
              f"   | {lj[0.0][i]:9.3f} {lj[args.eps][i] - lj[0.0][i]:+9.4f} {lj[-args.eps][i] - lj[0.0][i]:+9.4f}")

if __name__ == "__main__":
    main()
