"""Hand-written forward and backward passes of a :class:`BatchedMLP`, without autograd.

The SAC update spends most of its time in the MLPs; autograd and autocast add a cast, a copy
or a graph node around every one of their ops. Here a forward pass keeps what its backward
needs (each layer's input and each hidden layer's ELU output) and the backward is the chain
rule written out as ``bmm`` calls:

``z = b + x W``, ``h = act(z)``; given ``dL/dh``: ``dL/dz = dL/dh * act'(z)``,
``dL/dW = x^T dL/dz``, ``dL/db = sum_batch dL/dz``, ``dL/dx = dL/dz W^T``.

For ELU, ``act'(z) = 1`` where ``z > 0`` and ``h + 1`` elsewhere, so only ``h`` is kept.
With ``compute_dtype=bfloat16`` the matmuls read bf16 copies of the weights (cast once per
optimiser step by :meth:`MLPWeights.refresh`) and the ELU itself runs in fp32 (the exp-based
kernel, cheaper on this kind of CPU than bf16 ``elu``); gradients come back in fp32 for Adam.
The losses and the tanh-squashed Gaussian act on (G, B, <= 2N) tensors and keep autograd.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from torch.nn import functional as F

from r2r_toolkit.training.fast_sac.nets import BatchedMLP


def _elu_forward(z: torch.Tensor) -> torch.Tensor:
    """ELU (alpha 1) in fp32 as ``max(z, exp(min(z, 0)) - 1)``, returned in ``z``'s dtype."""
    z32 = z.float()
    h = z32.clamp(max=0.0).exp_().sub_(1.0)
    torch.maximum(z32, h, out=h)
    return h if z.dtype == torch.float32 else h.to(z.dtype)


_FORWARD = {"elu": _elu_forward, "relu": F.relu, "tanh": torch.tanh}


def _act_backward(activation: str, g: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """``dL/dz`` from ``dL/dh`` and the saved output ``h`` of the activation."""
    if activation == "elu":
        return torch.ops.aten.elu_backward(g, 1.0, 1.0, 1.0, True, h)
    if activation == "relu":
        return g * (h > 0)
    return g * (1.0 - h * h)  # tanh


class MLPWeights:
    """The weights of a :class:`BatchedMLP` as the manual passes read them.

    Parameters
    ----------
    net : BatchedMLP
        The fp32 master parameters (what Adam steps and checkpoints store).
    compute_dtype : torch.dtype
        ``float32`` (the masters themselves) or ``bfloat16`` (copies, see :meth:`refresh`).
    """

    def __init__(self, net: BatchedMLP, compute_dtype: torch.dtype = torch.float32) -> None:
        self.net, self.dtype = net, compute_dtype
        self.activation = net.activation
        self._forward_act = _FORWARD[net.activation]
        self._masters = [t.detach() for t in (*net.weights, *net.biases)]
        if compute_dtype == torch.float32:  # the masters themselves: nothing to refresh
            self._copies = self._masters
        else:
            self._copies = [torch.empty_like(t, dtype=compute_dtype) for t in self._masters]
        n = len(net.weights)
        self.w, self.b = self._copies[:n], self._copies[n:]
        self.refresh()

    @torch.no_grad()
    def refresh(self) -> None:
        """Re-read the masters (call after every change of the parameters, e.g. an Adam step)."""
        if self._copies is not self._masters:
            torch._foreach_copy_(self._copies, self._masters)


@dataclass
class Tape:
    """What :func:`forward` kept for :func:`backward`: layer inputs and hidden outputs."""

    inputs: list
    hidden: list


@torch.no_grad()
def forward(weights: MLPWeights, x: torch.Tensor, keep: bool = False) -> tuple[torch.Tensor, Optional[Tape]]:
    """Map ``x`` (G, B, in) to the output (G, B, out) in fp32; with ``keep`` also the tape."""
    x = x.to(weights.dtype)
    inputs, hidden = [], []
    last = len(weights.w) - 1
    for i, (w, b) in enumerate(zip(weights.w, weights.b, strict=True)):
        inputs.append(x)
        x = torch.baddbmm(b, x, w)
        if i < last:
            x = weights._forward_act(x)
            hidden.append(x)
    return x.float(), (Tape(inputs, hidden) if keep else None)


@torch.no_grad()
def backward(weights: MLPWeights, tape: Tape, grad_out: torch.Tensor, rows: Optional[int] = None,
             weight_grads: bool = True, input_grad: bool = False
             ) -> tuple[Optional[list], Optional[torch.Tensor]]:
    """Gradients of a loss whose gradient w.r.t. the output is ``grad_out`` (G, B', out).

    Parameters
    ----------
    rows : int, optional
        Use only the first ``rows`` batch rows of the tape (a forward over a larger batch whose
        other rows carry no gradient); ``None``: all.
    weight_grads : bool
        Return the parameter gradients (fp32, the order of ``BatchedMLP.parameters()``).
    input_grad : bool
        Return ``dL/dx`` (fp32).
    """
    g = grad_out.to(weights.dtype)
    n = len(weights.w)
    gw: list = [None] * n
    gb: list = [None] * n
    gx = None
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            h = tape.hidden[i]
            g = _act_backward(weights.activation, g, h if rows is None else h[:, :rows])
        x = tape.inputs[i] if rows is None else tape.inputs[i][:, :rows]
        if weight_grads:
            gw[i] = torch.bmm(x.transpose(1, 2), g).float()
            gb[i] = g.sum(1, keepdim=True, dtype=torch.float32)
        if i > 0 or input_grad:
            g_in = torch.bmm(g, weights.w[i].transpose(1, 2))
            if i == 0:
                gx = g_in.float()
            g = g_in
    grads = [t for pair in zip(gw, gb, strict=True) for t in pair] if weight_grads else None
    return grads, gx
