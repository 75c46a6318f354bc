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


def rollout(tr, eps: float, e: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Episode returns (m,) of a0 + eps d on run ``e``'s selection episodes: of the task's reward,
    and of the reward the critic regresses on (the learner's transform of it, undiscounted)."""
    line = tr.eval_lines[e]
    obs = line.reset(tr.selection_rng(e))
    m = obs.shape[0]
    ret, learner, alive = np.zeros(m), np.zeros(m), np.ones(m, bool)
    for _ in range(tr.spec.max_steps):
        view = torch.from_numpy(tr._view(obs.astype(np.float32))).view(1, m, -1)
        a0 = tr.sac.act(view)
        act = a0
        if eps != 0.0:
            a = a0.clone().requires_grad_(True)
            q = tr.sac._q(tr.sac.critic, view, a).amin(1).sum()
            (g,) = torch.autograd.grad(q, a)
            d = g / g.norm(dim=-1, keepdim=True).clamp_min(1e-12)
            act = (a0 + eps * d).clamp(-1.0, 1.0)
        res = line.step(tr._line_action(obs, act.detach().view(m, -1).numpy().astype(np.float64)))
        ret += np.where(alive, res.reward, 0.0)
        learner += np.where(alive, tr.learner_reward(np.asarray(res.reward, np.float32)) / tr.aids.reward_scale, 0.0)
        alive &= ~(res.terminated | res.truncated)
        obs = res.obs
        if not alive.any():
            break
    return ret, learner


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
        both = {e: rollout(tr, e) for e in (-args.eps, 0.0, args.eps)}
    j = {e: r[0] for e, r in both.items()}
    lj = {e: r[1] for e, r in both.items()}
    base = "lqr" if tr.base is not None else "feedforward"
    print(f"{args.run} at step {tr.t} (base {base}), {len(j[0.0])} selection episodes, eps {args.eps}")
    for e in (-args.eps, 0.0, args.eps):
        print(f"  J(a0 {e:+.3f} d) = {j[e].mean():.4f}")
    up = float(np.mean(j[args.eps] > j[0.0]))
    down = float(np.mean(j[-args.eps] > j[0.0]))
    print(f"  episodes where +eps beats a0: {up:.2f}; where -eps beats a0: {down:.2f}")
    print("  per episode: J(a0), J(+eps) - J(a0), J(-eps) - J(a0); then the same for the critic's reward (/ reward_scale)")
    for i in np.argsort(j[0.0]):
        print(f"    {j[0.0][i]:10.3f} {j[args.eps][i] - j[0.0][i]:+9.4f} {j[-args.eps][i] - j[0.0][i]:+9.4f}"
              f"   | {lj[0.0][i]:9.3f} {lj[args.eps][i] - lj[0.0][i]:+9.4f} {lj[-args.eps][i] - lj[0.0][i]:+9.4f}")


if __name__ == "__main__":
    main()
