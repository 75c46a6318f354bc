"""Batched MLPs: every weight carries a leading group axis, so G networks run as one bmm chain.

The actor of E runs is one :class:`BatchedMLP` with G = E; the two critics of E runs are one
with G = 2E (group ``2 e + c`` is critic ``c`` of run ``e``). Weights are stored input-major,
``W[g]`` of shape (in, out) (the transpose of ``torch.nn.Linear.weight``), so a layer is
``torch.baddbmm(b, x, W)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import torch
from torch.nn import functional as F


class _FastELU(torch.autograd.Function):
    """ELU (alpha = 1) as ``max(x, exp(min(x, 0)) - 1)``: on CPU ``exp`` is several times
    cheaper than the ``expm1`` of ``F.elu`` (equal to it within 1 ulp of 1 near 0); the
    backward is ATen's own ``elu_backward`` on the saved output."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        y = torch.maximum(x, x.clamp(max=0.0).exp_().sub_(1.0))
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, g: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        (y,) = ctx.saved_tensors
        return torch.ops.aten.elu_backward(g, 1.0, 1.0, 1.0, True, y)


def elu(x: torch.Tensor) -> torch.Tensor:
    """ELU: the exp-based kernel in fp32, ``F.elu`` otherwise (bf16 gains nothing from it)."""
    if x.dtype == torch.float32:
        return _FastELU.apply(x)
    return F.elu(x)


ACTIVATIONS = {"elu": elu, "relu": F.relu, "tanh": torch.tanh}

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's clamp of the actor's log-std
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_TANH_EPS = 1e-6  # SB3's TanhBijector epsilon in log(1 - tanh(x)^2 + eps)


def flat_views(flat: torch.Tensor, shapes: Sequence[Sequence[int]]) -> list[torch.Tensor]:
    """Consecutive views of ``flat`` with the given shapes (their sizes must add up to its length)."""
    views, at = [], 0
    for shape in shapes:
        n = math.prod(shape)
        views.append(flat[at:at + n].view(*shape))
        at += n
    if at != flat.numel():
        raise ValueError(f"flat_views: shapes hold {at} values, the buffer {flat.numel()}")
    return views


class BatchedMLP:
    """G independent MLPs of the same shape, as tensors with a leading group axis.

    Parameters
    ----------
    groups : int
        Number of networks G.
    sizes : sequence of int
        Layer widths ``[in, hidden..., out]``.
    activation : {"elu", "relu", "tanh"}
        Applied after every hidden layer (not after the output layer).
    dtype : torch.dtype

    Attributes
    ----------
    flat : torch.Tensor
        All parameters, one after another in :meth:`parameters` order; ``weights`` and
        ``biases`` are views of it.
    """

    def __init__(self, groups: int, sizes: Sequence[int], activation: str = "elu",
                 dtype: torch.dtype = torch.float32):
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation={activation!r}: allowed {', '.join(ACTIVATIONS)}")
        self.groups, self.sizes, self.activation = int(groups), tuple(int(s) for s in sizes), activation
        self._act = ACTIVATIONS[activation]
        shapes = [((groups, a, b), (groups, 1, b)) for a, b in zip(self.sizes[:-1], self.sizes[1:], strict=True)]
        # one flat buffer in parameters() order: whole-network copies, casts and Polyak steps are one call
        self.flat = torch.zeros(sum(math.prod(s) for pair in shapes for s in pair), dtype=dtype)
        views = flat_views(self.flat, [s for pair in shapes for s in pair])
        for v in views:
            v.requires_grad_(True)
        self.weights, self.biases = views[0::2], views[1::2]

    def parameters(self) -> list[torch.Tensor]:
        """Weights then biases, layer by layer (a fixed order for optimisers and checkpoints)."""
        return [t for pair in zip(self.weights, self.biases, strict=True) for t in pair]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Map ``x`` (G, B, in) to (G, B, out)."""
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = self._act(x)
        return x

    __call__ = forward

    @torch.no_grad()
    def orthogonal_init(self, generators: Sequence[torch.Generator], hidden_gain: float, out_gain: float,
                        groups_per_generator: int = 1, out_chunks: int = 1) -> None:
        """Orthogonal weights (as ``nn.init.orthogonal_`` on each (out, in) matrix), zero biases.

        Group ``g`` draws from ``generators[g // groups_per_generator]``, layer by layer within a
        group, so one run's initial weights do not depend on how many runs share the batch.
        The output layer is initialised as ``out_chunks`` separate matrices (the actor's mean
        and log-std heads, two ``nn.Linear`` in SB3).
        """
        for g in range(self.groups):
            gen = generators[g // groups_per_generator]
            for i, w in enumerate(self.weights):
                last = i == len(self.weights) - 1
                gain = out_gain if last else hidden_gain
                for cols in torch.arange(w.shape[2]).chunk(out_chunks if last else 1):
                    m = torch.empty(len(cols), w.shape[1], dtype=torch.float32)
                    torch.nn.init.orthogonal_(m, gain=gain, generator=gen)
                    w[g][:, cols] = m.t()
        for b in self.biases:
            b.zero_()

    def state(self) -> list[torch.Tensor]:
        """Detached copies of the parameters."""
        return [p.detach().clone() for p in self.parameters()]

    @torch.no_grad()
    def load(self, tensors: Sequence[torch.Tensor]) -> None:
        """Copy ``tensors`` (as :meth:`state` returns them) into the parameters."""
        for p, t in zip(self.parameters(), tensors, strict=True):
            p.copy_(t)


@dataclass
class HeadTape:
    """One pass of the tanh-squashed Gaussian with what its hand-written backward needs."""

    action: torch.Tensor      # (G, B, N) tanh(u)
    log_prob: torch.Tensor    # (G, B)
    std: torch.Tensor         # (G, B, N) exp(clamped log-std)
    eps: torch.Tensor         # (G, B, N)
    in_range: torch.Tensor    # (G, B, N) where the raw log-std lies inside the clamp (its gradient passes)


def squashed_gaussian_with_tape(out: torch.Tensor, eps: torch.Tensor, n_act: int) -> HeadTape:
    """:func:`squashed_gaussian` with noise, keeping ``std``, ``eps`` and the clamp mask."""
    mean, raw = out[..., :n_act], out[..., n_act:]
    log_std = raw.clamp(LOG_STD_MIN, LOG_STD_MAX)
    std = log_std.exp()
    a = torch.tanh(mean + std * eps)
    log_prob = (-0.5 * eps.square() - log_std - _HALF_LOG_2PI).sum(-1)
    log_prob = log_prob - torch.log(1.0 - a.square() + _TANH_EPS).sum(-1)
    return HeadTape(a, log_prob, std, eps, (raw >= LOG_STD_MIN) & (raw <= LOG_STD_MAX))


def squashed_gaussian(out: torch.Tensor, eps: Optional[torch.Tensor], n_act: int
                      ) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
    """Actions and log-probabilities of SB3's tanh-squashed diagonal Gaussian.

    Parameters
    ----------
    out : torch.Tensor
        Actor output (G, B, 2 n_act): mean then (unclamped) log-std.
    eps : torch.Tensor or None
        Standard normal noise (G, B, n_act) of the reparameterisation; ``None`` for the
        deterministic action ``tanh(mean)`` (then no log-prob).
    n_act : int

    Returns
    -------
    action : torch.Tensor
        (G, B, n_act) in (-1, 1).
    log_prob : torch.Tensor or None
        (G, B): ``sum_i log N(u_i; mean_i, std_i) - sum_i log(1 - tanh(u_i)^2 + 1e-6)``.
    """
    if eps is None:
        return torch.tanh(out[..., :n_act]), None
    tape = squashed_gaussian_with_tape(out, eps, n_act)
    return tape.action, tape.log_prob
