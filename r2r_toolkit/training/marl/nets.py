"""Networks of the multi-agent learners: MLPs with one weight set per parameter group.

A group is every roller (``sharing=shared``: one network, so a policy runs on a line of any
length) or one roller (``sharing=per_agent``: N networks, evaluated in one batched product). Inputs
are laid out ``(..., N, features)``; the output keeps the roller axis.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import torch
from torch import nn

ACTIVATIONS = {"tanh": torch.tanh, "elu": torch.nn.functional.elu, "relu": torch.relu}
LOG_STD_BOUNDS = (-10.0, 1.0)  # pre-tanh log-std of the SAC actor


class GroupMLP(nn.Module):
    """An MLP with ``groups`` independent weight sets over the roller axis.

    Parameters
    ----------
    sizes : sequence of int
        Input, hidden and output widths.
    groups : int
        1 (shared over rollers) or N (one per roller).
    activation : str
        ``tanh`` | ``elu`` | ``relu`` (between layers; the output is linear).
    out_gain : float
        Orthogonal init gain of the last layer (hidden layers: sqrt 2); biases zero.
    generator : torch.Generator, optional
        Draws the initial weights.
    """

    def __init__(self, sizes: Sequence[int], groups: int, activation: str, out_gain: float = 1.0,
                 generator: Optional[torch.Generator] = None) -> None:
        super().__init__()
        self.sizes, self.groups, self.activation = tuple(int(s) for s in sizes), int(groups), activation
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        last = len(self.sizes) - 2
        for i, (a, b) in enumerate(zip(self.sizes[:-1], self.sizes[1:], strict=True)):
            w = torch.empty(self.groups, a, b)
            gain = out_gain if i == last else math.sqrt(2.0)
            for g in range(self.groups):
                w[g] = _orthogonal(b, a, gain, generator).T
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(torch.zeros(self.groups, b)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        act = ACTIVATIONS[self.activation]
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if self.groups == 1:
                x = x @ w[0] + b[0]
            else:
                x = torch.einsum("...ni,nio->...no", x, w) + b
            if i < n - 1:
                x = act(x)
        return x


def _orthogonal(rows: int, cols: int, gain: float, generator: Optional[torch.Generator]) -> torch.Tensor:
    """An orthogonal (rows, cols) matrix times ``gain`` (torch's ``orthogonal_``, with a generator)."""
    flat = torch.randn(max(rows, cols), min(rows, cols), generator=generator)
    q, r = torch.linalg.qr(flat)
    q = q * torch.sign(torch.diagonal(r))
    if rows < cols:
        q = q.T
    return gain * q[:rows, :cols]


def anchored_head(mlp: GroupMLP, x: torch.Tensor, obs_dim: int, anchored: bool) -> torch.Tensor:
    """``mlp(x)``, or for an anchored input ``[o, anchor(o)]`` the first output of ``mlp(o)``
    minus that of ``mlp(anchor(o))`` (the other outputs of ``mlp(o)`` unchanged)."""
    if not anchored:
        return mlp(x)
    out = mlp(x[..., :obs_dim])
    ref = mlp(x[..., obs_dim:])[..., :1]
    return torch.cat([out[..., :1] - ref, out[..., 1:]], -1)


class GaussianActor(nn.Module):
    """PPO's actor: a Gaussian over each roller's normalised action, mean from its local observation.

    The std is one parameter per group (state-independent), learned or fixed. ``anchored``: the
    input is ``[o, anchor(o)]`` and the mean ``m(o) - m(anchor(o))``.
    """

    def __init__(self, obs_dim: int, net_arch: Sequence[int], groups: int, activation: str, init_std: float,
                 out_gain: float, learn_std: bool, generator: Optional[torch.Generator] = None,
                 anchored: bool = False) -> None:
        super().__init__()
        self.obs_dim, self.anchored = int(obs_dim), bool(anchored)
        self.mlp = GroupMLP([obs_dim, *net_arch, 1], groups, activation, out_gain, generator)
        self.log_std = nn.Parameter(torch.full((groups, 1), math.log(init_std)), requires_grad=bool(learn_std))

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        return anchored_head(self.mlp, x, self.obs_dim, self.anchored)

    def dist(self, x: torch.Tensor) -> torch.distributions.Normal:
        mean = self.mean(x)
        std = self.log_std.exp().expand_as(mean)  # (G, 1) broadcasts over (..., N, 1) for G = 1 and G = N
        return torch.distributions.Normal(mean, std)

    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        return self.mean(x).clamp(-1.0, 1.0)


class SquashedActor(nn.Module):
    """SAC's actor: tanh of a Gaussian whose mean and log-std come from the local observation."""

    def __init__(self, obs_dim: int, net_arch: Sequence[int], groups: int, activation: str, init_std: float,
                 out_gain: float, generator: Optional[torch.Generator] = None, anchored: bool = False) -> None:
        super().__init__()
        self.obs_dim, self.anchored = int(obs_dim), bool(anchored)
        self.mlp = GroupMLP([obs_dim, *net_arch, 2], groups, activation, out_gain, generator)
        with torch.no_grad():
            self.mlp.biases[-1][:, 1] = math.log(init_std)

    def sample(self, x: torch.Tensor, generator: Optional[torch.Generator] = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(action in (-1, 1), log-prob) per roller: shapes (..., N, 1) and (..., N)."""
        out = anchored_head(self.mlp, x, self.obs_dim, self.anchored)
        mean, log_std = out[..., :1], out[..., 1:].clamp(*LOG_STD_BOUNDS)
        std = log_std.exp()
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
        pre = mean + std * eps
        a = torch.tanh(pre)
        logp = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).squeeze(-1)
        logp = logp - (2.0 * (math.log(2.0) - pre - torch.nn.functional.softplus(-2.0 * pre))).squeeze(-1)
        return a, logp

    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(anchored_head(self.mlp, x, self.obs_dim, self.anchored)[..., :1])
