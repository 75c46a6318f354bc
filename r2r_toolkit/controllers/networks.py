"""The paper's SAC networks: policy kwargs and orthogonal initialisation.

SB3's ``ortho_init`` exists only for its on-policy algorithms, so for SAC every ``nn.Linear`` of
the actor and both critics (and their targets, copied afterwards) is re-initialised here with
``nn.init.orthogonal_``, biases zero. Gains: sqrt(2) for hidden layers (ELU/ReLU), 0.01 for the
actor's mean and log-std heads (near-zero initial residual action), 1.0 for the Q outputs, the
same choice as SB3's on-policy ``ortho_init``.
"""

from __future__ import annotations

from typing import Any, Sequence

ACTIVATIONS = ("elu", "relu", "tanh")


def activation_class(name: str):
    """The torch activation class named ``name`` (elu | relu | tanh)."""
    import torch.nn as nn

    table = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}
    if name not in table:
        raise ValueError(f"algo.activation={name!r}: must be one of {', '.join(ACTIVATIONS)}")
    return table[name]


def policy_kwargs(net_arch: Sequence[int], activation: str = "elu") -> dict[str, Any]:
    """SB3 ``policy_kwargs``: the same hidden layers for the actor (pi) and both critics (qf)."""
    arch = [int(h) for h in net_arch]
    if not arch or any(h < 1 for h in arch):
        raise ValueError(f"algo.net_arch={list(net_arch)}: need one or more positive layer widths")
    return {"net_arch": {"pi": list(arch), "qf": list(arch)}, "activation_fn": activation_class(activation)}


def _init_linear(layer, gain: float) -> None:
    import torch.nn as nn

    nn.init.orthogonal_(layer.weight, gain=gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)


def orthogonal_init(policy, hidden_gain: float = 2 ** 0.5, actor_out_gain: float = 0.01,
                    critic_out_gain: float = 1.0) -> int:
    """Orthogonally initialise an SB3 ``SACPolicy`` in place; return the number of layers touched.

    Hidden layers of ``actor.latent_pi`` and of every critic's Q-net get ``hidden_gain``; the
    actor's ``mu`` and ``log_std`` heads ``actor_out_gain``; each Q-net's last Linear
    ``critic_out_gain``. The target critics are then copied from the critics.
    """
    import torch
    import torch.nn as nn

    count = 0
    with torch.no_grad():
        for layer in policy.actor.latent_pi.modules():
            if isinstance(layer, nn.Linear):
                _init_linear(layer, hidden_gain)
                count += 1
        for head in (policy.actor.mu, policy.actor.log_std):
            if isinstance(head, nn.Linear):
                _init_linear(head, actor_out_gain)
                count += 1
        for qnet in policy.critic.q_networks:
            linears = [m for m in qnet.modules() if isinstance(m, nn.Linear)]
            for layer in linears[:-1]:
                _init_linear(layer, hidden_gain)
            _init_linear(linears[-1], critic_out_gain)
            count += len(linears)
        policy.critic_target.load_state_dict(policy.critic.state_dict())
    return count
