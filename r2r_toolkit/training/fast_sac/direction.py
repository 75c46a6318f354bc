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
    from r2r_toolkit.training.baselines import policy_returns

    line, sac, n = tr.eval_lines[e], tr.sac, tr.n
    m = line.n_envs
    learner, stepped, ref0 = np.zeros(m), np.zeros(m, bool), []

    def act(obs: np.ndarray) -> np.ndarray:
        if not ref0:
            ref0.append(obs[:, 2 * n:3 * n].copy())  # the episodes' first tension references
        views = torch.zeros(tr.E, m, obs.shape[-1])
        views[e] = torch.from_numpy(tr._view(obs.astype(np.float32)))
        a = sac.act(views)  # (E, m, A): run e's rows are used
        if eps != 0.0:
            a = a.clone().requires_grad_(True)
            (g,) = torch.autograd.grad(sac._q(sac.critic, views, a).amin(1)[e].sum(), a)
            a = (a + eps * g / g.norm(dim=-1, keepdim=True).clamp_min(1e-12)).clamp(-1.0, 1.0)
        return tr._line_action(obs, a[e].detach().numpy().astype(np.float64))

    def on_step(res, alive: np.ndarray) -> None:
        r = np.asarray(res.reward)
        learner[:] += np.where(alive, tr.learner_reward(r.astype(np.float32)) / tr.aids.reward_scale, 0.0)
        stepped[:] |= alive & np.any(res.obs[:, 2 * n:3 * n] != ref0[0], axis=1)

    task = policy_returns(line, act, tr.selection_rng(e), on_step)
    return task, learner, stepped
