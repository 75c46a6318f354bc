"""Copy weights between a Stable-Baselines3 SAC and one run of a :class:`BatchedSAC`.

Used by the equivalence test and the benchmark: given the same weights, batch and noise, one
update of each must agree to float tolerance.
"""

from __future__ import annotations

from typing import Any

import torch

from r2r_toolkit.training.fast_sac.sac import BatchedSAC


def _linears(seq: Any) -> list[torch.nn.Linear]:
    return [m for m in seq if isinstance(m, torch.nn.Linear)]


@torch.no_grad()
def copy_from_sb3(model: Any, fast: BatchedSAC, run: int = 0) -> None:
    """Load SB3 SAC ``model``'s actor, critics, targets and log-temperature into run ``run``.

    The SB3 policy must have ``share_features_extractor=False`` (its SAC default), flat
    observations and the same ``net_arch`` for actor and critics.
    """
    actor = model.policy.actor
    layers = _linears(actor.latent_pi)
    for i, lin in enumerate(layers):
        fast.actor.weights[i][run].copy_(lin.weight.t())
        fast.actor.biases[i][run, 0].copy_(lin.bias)
    A = fast.hp.act_dim
    fast.actor.weights[-1][run, :, :A].copy_(actor.mu.weight.t())
    fast.actor.weights[-1][run, :, A:].copy_(actor.log_std.weight.t())
    fast.actor.biases[-1][run, 0, :A].copy_(actor.mu.bias)
    fast.actor.biases[-1][run, 0, A:].copy_(actor.log_std.bias)
    for net, sb3 in ((fast.critic, model.policy.critic), (fast.critic_target, model.policy.critic_target)):
        for c, qf in enumerate(sb3.q_networks):
            for i, lin in enumerate(_linears(qf)):
                net.weights[i][2 * run + c].copy_(lin.weight.t())
                net.biases[i][2 * run + c, 0].copy_(lin.bias)
    fast.log_alpha[run] = model.log_ent_coef.detach().reshape(())
    fast.refresh_weights()

