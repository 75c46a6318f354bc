"""Does the critic's action gradient point uphill? Returns of the deployed policy stepped along it.

The actor's update follows ``grad_a min_c Q_c(s, a)`` (plus the entropy term). On a run's own
selection episodes (the same reference draws, steps and noise as its learning curve) this rolls out
the deployed policy ``a0(s)`` and ``a0(s) + eps d(s)``, ``d(s) = grad_a min_c Q_c(s, a0(s)) / |.|``
(learner action units; the lines receive them through the run's base, if any). Where the critic is
right, ``J(+eps) > J(0) > J(-eps)``; where ``+eps`` loses, the update moves the policy downhill.
``python tools/critic_direction.py <run folder>`` prints it for a run's latest checkpoint.
"""

from __future__ import annotations

import numpy as np
import torch


def direction_returns(tr, eps: float, e: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episode returns (m,) of ``a0 + eps d`` on run ``e``'s selection episodes.

    Parameters
    ----------
    tr : FastSACTrainer
        A trainer (its actor, critics, base and selection episodes are used; call it inside
        ``tr.sac.deployed_actor()`` for a Polyak-averaged actor).
    eps : float
        Step along the unit gradient (learner action units); 0 scores the deployed policy itself.
    e : int
        Which run of the batch.

    Returns
    -------
    task, learner : ndarray (m,)
        Undiscounted returns of the task's reward and of the reward the critic regresses on
        (the learner's transform of it, divided by its reward scale).
    stepped : ndarray (m,) of bool
        Whether the episode's tension reference changes (a reference step) before it ends.
    """
    line = tr.eval_lines[e]
    obs = line.reset(tr.selection_rng(e))
    m = obs.shape[0]
    ret, learner, alive = np.zeros(m), np.zeros(m), np.ones(m, bool)
    n = tr.n
    ref0, stepped = obs[:, 2 * n:3 * n].copy(), np.zeros(m, bool)
    sac = tr.sac
    for _ in range(tr.spec.max_steps):
        view = torch.from_numpy(tr._view(obs.astype(np.float32)))
        views = torch.zeros(tr.E, m, view.shape[-1])
        views[e] = view
        act = sac.act(views)  # (E, m, A): run e's rows are used
        if eps != 0.0:
            a = act.clone().requires_grad_(True)
            q = sac._q(sac.critic, views, a).amin(1)[e].sum()
            (g,) = torch.autograd.grad(q, a)
            act = (act + eps * g / g.norm(dim=-1, keepdim=True).clamp_min(1e-12)).clamp(-1.0, 1.0)
        act = act[e]
        res = line.step(tr._line_action(obs, act.detach().numpy().astype(np.float64)))
        r = np.asarray(res.reward)
        ret += np.where(alive, r, 0.0)
        learner += np.where(alive, tr.learner_reward(r.astype(np.float32)) / tr.aids.reward_scale, 0.0)
        alive &= ~(res.terminated | res.truncated)
        obs = res.obs
        stepped |= alive & np.any(obs[:, 2 * n:3 * n] != ref0, axis=1)
        if not alive.any():
            break
    return ret, learner, stepped

