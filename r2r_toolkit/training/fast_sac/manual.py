"""Hand-written forward and backward passes of a :class:`BatchedMLP`, without autograd.

The SAC update spends most of its time in the MLPs; autograd and autocast add a cast, a copy
or a graph node around every one of their ops. Here a forward pass keeps what its backward
needs (each layer's input and each hidden layer's ELU output) and the backward is the chain
rule written out as ``bmm`` calls:

``z = b + x W``, ``h = act(z)``; given ``dL/dh``: ``dL/dz = dL/dh * act'(z)``,
``dL/dW = x^T dL/dz``, ``dL/db = sum_batch dL/dz``, ``dL/dx = dL/dz W^T``.

For ELU, ``act'(z) = 1`` where ``z > 0`` and ``h + 1`` elsewhere, so only ``h`` is kept.
Where the C kernels of :mod:`.kernels` are built, a hidden layer is ``bmm`` plus one fused pass
(bias in fp32, ELU, rounding to the compute dtype) and its backward one more (ELU derivative and
bias gradient); otherwise ``baddbmm`` and the eager ops. In bf16 on a CPU with Intel AMX each of
those pairs is one call of ``amx_kernels.c`` instead (:class:`MLPWeights` ``amx``), with the
same bits. With ``compute_dtype=bfloat16`` the
matmuls read bf16 copies of the weights (cast once per optimiser step by
:meth:`MLPWeights.refresh`), the elementwise arithmetic is fp32, and gradients come back in fp32
for Adam. :func:`squashed_gaussian_backward` does the same for the actor's tanh-squashed Gaussian head
(forward: :func:`.nets.squashed_gaussian_with_tape`).

None of these passes records an autograd graph as long as its inputs need no gradient (the
weights here are detached views of the parameters); :class:`.sac.BatchedSAC` calls them under
one ``torch.no_grad()`` per update rather than one per call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from torch.nn import functional as F

from r2r_toolkit.training.fast_sac import kernels
from r2r_toolkit.training.fast_sac.nets import _TANH_EPS, BatchedMLP, HeadTape, flat_views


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
    elu_kernel : {"auto", "c", "eager"}
        Whether the C kernels of :mod:`.kernels` are used (``c``; ``auto``: where they build,
        else the eager ops; ``eager``: never): the fused bias + ELU of the hidden layers (ELU
        nets), the width-1 output layer (critics) and the casts.
    amx : {"auto", "on", "off"}
        bf16 ELU nets with the C kernels: the hidden layers whose widths are multiples of
        :data:`.kernels.AMX_BLOCK` run on Intel AMX (``amx_kernels.c``: the matmul with its bias +
        ELU, and the input gradient with the ELU backward below it, each one call; the same bits
        as ``torch.bmm`` and the C kernels), and so do the actor's output layer and the critics'
        input gradient. ``auto``: where the CPU offers AMX; ``on``: an error where it does not;
        ``off``: ``torch.bmm``.

    Attributes
    ----------
    lib : ctypes.CDLL or None
        The C kernels, where used.
    grads : list of torch.Tensor
        fp32 gradient buffers in ``BatchedMLP.parameters()`` order, views of one flat buffer;
        :func:`backward` writes into them, so they can stay the parameters' ``.grad``.
    """

    def __init__(self, net: BatchedMLP, compute_dtype: torch.dtype = torch.float32,
                 elu_kernel: str = "auto", amx: str = "auto") -> None:
        self.net, self.dtype = net, compute_dtype
        self.activation = net.activation
        if elu_kernel not in kernels.CHOICES:
            raise ValueError(f"elu_kernel={elu_kernel!r}: allowed {', '.join(kernels.CHOICES)}")
        self.lib = None if elu_kernel == "eager" else kernels.load(required=elu_kernel == "c")
        self._lib = self.lib if net.activation == "elu" else None  # the fused ELU layers
        self._forward_act = _FORWARD[net.activation]
        self._masters = [t.detach() for t in net.parameters()]
        self._flat32 = net.flat
        shapes = [t.shape for t in self._masters]
        if compute_dtype == torch.float32:  # the masters themselves: nothing to refresh
            self._flat_copy, copies = None, self._masters
        else:
            self._flat_copy = torch.empty(net.flat.numel(), dtype=compute_dtype)
            copies = flat_views(self._flat_copy, shapes)
        self._grad_flat = torch.zeros(net.flat.numel())
        self.grads = flat_views(self._grad_flat, shapes)
        self.w, self.b = copies[0::2], copies[1::2]
        # the bf16 copies in parameters() order (None in fp32: the masters are read directly)
        self.copies = [None] * len(copies) if self._flat_copy is None else list(copies)
        self.w32, self.b32 = self._masters[0::2], self._masters[1::2]
        self.gw32, self.gb32 = self.grads[0::2], self.grads[1::2]
        # A narrow output layer after an ELU layer in C (benchmarks/fast_sac.py --mode kernels): forward for width 1
        # (the critics; bmm is faster for the actor's 2A outputs), backward (fused with the ELU backward before it)
        # for width 1 and, for one group (one run), up to kernels.DENSE_MAX_OUT (bmm is faster for G > 1 there).
        hidden = self._lib is not None and len(net.sizes) > 2
        self.narrow_out = hidden and net.sizes[-1] == 1
        self.narrow_out_backward = self.narrow_out or (hidden and net.groups == 1
                                                       and net.sizes[-1] <= kernels.DENSE_MAX_OUT)
        self._grad16_flat: Optional[torch.Tensor] = None
        self.gw16: list = []
        self.bf16_weight_grads = False
        if amx not in kernels.AMX_CHOICES:
            raise ValueError(f"amx={amx!r}: allowed {', '.join(kernels.AMX_CHOICES)}")
        self.amx_lib = None
        if amx != "off" and self._lib is not None and compute_dtype == torch.bfloat16:
            self.amx_lib = kernels.load_amx(required=amx == "on")
        elif amx == "on":
            raise ValueError("amx=on needs bf16, the C kernels (elu_kernel auto or c) and an ELU net")
        # the hidden layers i (input sizes[i], output sizes[i + 1], ELU after) that run on AMX: their
        # output width a multiple of 32, W packed for x W (wv); an output layer other than the C one
        # too where its input width is a multiple of 32. W packed for g W^T (wtv) on first use.
        last = len(net.sizes) - 2
        self.amx_layers = [i for i in range(last)
                           if self.amx_lib is not None and kernels._amx_shape_ok(net.sizes[i + 1])]
        if self.amx_lib is not None and not self.narrow_out and kernels._amx_shape_ok(net.sizes[last]):
            self.amx_layers.append(last)
        self.wv: dict = {i: torch.empty(self.w[i].shape[0] * kernels.amx_packed_size(*self.w[i].shape[1:]),
                                        dtype=torch.bfloat16) for i in self.amx_layers}
        self.wtv: dict = {}
        self._amx_scratch = torch.empty(0, dtype=torch.bfloat16)
        self._workspace: dict = {}
        self.refresh()

    def buffer(self, key, shape: tuple, dtype: torch.dtype) -> Optional[torch.Tensor]:
        """The tensor kept for call site ``key`` across updates (made on first use or when the shape
        changes), or ``None`` for ``key=None`` (the kernel then allocates). Each key must be used once
        per update: its contents last until that call site runs again."""
        if key is None:
            return None
        t = self._workspace.get(key)
        if t is None or tuple(t.shape) != tuple(shape) or t.dtype != dtype:
            t = self._workspace[key] = torch.empty(shape, dtype=dtype)
        return t

    def keep_bf16_weight_grads(self) -> None:
        """From now on :func:`backward` leaves the weight gradients its bf16 ``bmm`` computes in
        bf16 (``gw16``) instead of casting them into the fp32 ``grads``; :attr:`adam_grads`
        names where each parameter's gradient is. For an optimiser that reads bf16 gradients."""
        if self.dtype != torch.bfloat16 or self.bf16_weight_grads:
            return
        self._grad16_flat = torch.zeros(self._grad_flat.numel(), dtype=torch.bfloat16)
        self.gw16 = flat_views(self._grad16_flat, [t.shape for t in self._masters])[0::2]
        self.bf16_weight_grads = True

    @property
    def adam_grads(self) -> list:
        """Each parameter's gradient after :func:`backward`, in ``parameters()`` order: the fp32
        ``grads``, or for the weights of bf16 ``bmm`` layers after :meth:`keep_bf16_weight_grads`
        their bf16 ``gw16`` (the C output layer's stay fp32)."""
        if not self.bf16_weight_grads:
            return self.grads
        n = len(self.w)
        return [t for i in range(n) for t in ((self.gw32[i] if i == n - 1 and self.narrow_out_backward
                                                else self.gw16[i]), self.gb32[i])]

    @property
    def fused_elu(self) -> bool:
        """Whether the hidden layers run through the fused bias + ELU kernel."""
        return self._lib is not None

    @property
    def flat_copy(self) -> Optional[torch.Tensor]:
        """The compute-dtype copy of ``net.flat`` (``None`` in fp32: the masters are used)."""
        return self._flat_copy

    def hidden_layer(self, i: int, x: torch.Tensor, tag=None) -> torch.Tensor:
        """``act(b_i + x W_i)`` for hidden layer ``i``: one AMX call (into the workspace buffer of
        ``tag`` where given), ``bmm`` + fused kernel, or ``baddbmm`` + eager."""
        if i in self.wv and x.shape[1] % kernels.AMX_BLOCK == 0:
            out = self.buffer(None if tag is None else (tag, "h", i), (x.shape[0], x.shape[1], self.w[i].shape[2]),
                              torch.bfloat16)
            return kernels.amx_linear_elu(self.amx_lib, x, self.wv[i], self.b32[i], out)
        if self._lib is not None:
            return kernels.bias_elu_(self._lib, torch.bmm(x, self.w[i]), self.b32[i])
        return self._forward_act(torch.baddbmm(self.b[i], x, self.w[i]))

    @torch.no_grad()
    def refresh(self) -> None:
        """Re-read the masters (call after every change of the parameters, e.g. an Adam step)."""
        if self._flat_copy is None:
            return
        if self.lib is None:
            self._flat_copy.copy_(self._flat32)
        else:
            kernels.copy_cast_(self.lib, self._flat_copy, self._flat32)
        self.pack()

    def pack(self) -> None:
        """Re-pack the AMX layers' weights from the bf16 copies (after every change of those copies)."""
        for i in self.amx_layers:
            kernels.amx_pack(self.amx_lib, self.w[i], self.wv[i], self.wtv.get(i))

    def _packed_t(self, i: int) -> torch.Tensor:
        """Layer ``i``'s W packed for ``g W^T`` (allocated and packed on first use, re-packed by :meth:`pack`)."""
        t = self.wtv.get(i)
        if t is None:
            t = self.wtv[i] = torch.empty_like(self.wv[i])
            kernels.amx_pack(self.amx_lib, self.w[i], None, t)
        return t

    def amx_weight_grad(self, i: int, x: torch.Tensor, g: torch.Tensor) -> bool:
        """``gw16[i] <- x^T g`` on AMX where layer ``i``'s output width and the rows allow (then True)."""
        rows, n = g.shape[1], g.shape[2]
        if (self.amx_lib is None or not self.bf16_weight_grads or i >= len(self.w) - 1
                or not kernels._amx_shape_ok(rows, n)):
            return False
        need = kernels.amx_scratch_size(rows, x.shape[2], n)
        if self._amx_scratch.numel() < need:
            self._amx_scratch = torch.empty(need, dtype=torch.bfloat16)
        kernels.amx_weight_grad(self.amx_lib, x, g, self.gw16[i], self._amx_scratch)
        return True

    def amx_input_grad(self, i: int, rows: int) -> bool:
        """Whether :func:`backward` takes layer ``i``'s input gradient (with the ELU backward below it)
        on AMX: a layer on AMX whose input and output widths and ``rows`` are multiples of 32."""
        return 0 < i in self.wv and kernels._amx_shape_ok(rows, self.w[i].shape[1], self.w[i].shape[2])

    def grad_into(self, out: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """``out.copy_(t)`` for a bf16 ``t`` (the C cast where the kernels are built); returns ``out``."""
        if self.lib is None or not t.is_contiguous():
            return out.copy_(t)
        return kernels.copy_cast_(self.lib, out, t)


@dataclass
class Tape:
    """What :func:`forward` kept for :func:`backward`: layer inputs and hidden outputs."""

    inputs: list
    hidden: list


def forward(weights: MLPWeights, x: torch.Tensor, keep: bool = False, tag=None
            ) -> tuple[torch.Tensor, Optional[Tape]]:
    """Map ``x`` (G, B, in) to the output (G, B, out) in fp32; with ``keep`` also the tape.

    ``tag`` names the call site: the AMX layers then write into buffers kept across updates
    (:meth:`MLPWeights.buffer`), valid until the same call site runs again."""
    x = x.to(weights.dtype)
    inputs, hidden = [], []
    last = len(weights.w) - 1
    for i in range(last + 1):
        inputs.append(x)
        if i < last:
            x = weights.hidden_layer(i, x, tag)
            hidden.append(x)
        elif weights.narrow_out:
            x = kernels.dense_forward(weights.lib, x, weights.w32[i], weights.b32[i])
        elif i in weights.wv and x.shape[1] % kernels.AMX_BLOCK == 0:
            out = weights.buffer(None if tag is None else (tag, "out"), (x.shape[0], x.shape[1], weights.w[i].shape[2]),
                                 torch.float32)
            x = kernels.amx_linear_out(weights.amx_lib, x, weights.wv[i], weights.b[i], out)
        else:
            x = torch.baddbmm(weights.b[i], x, weights.w[i])
    return x.float(), (Tape(inputs, hidden) if keep else None)


def _rows(t: torch.Tensor, rows: Optional[int]) -> torch.Tensor:
    """The first ``rows`` rows of a tape entry (G, B, C); for G = 1 with the strides of a
    contiguous tensor (a strided batch axis makes ``bmm`` copy a transposed operand, slowly)."""
    if rows is None or rows == t.shape[1]:
        return t
    if t.shape[0] == 1:
        return t.as_strided((1, rows, t.shape[2]), (rows * t.shape[2], t.shape[2], 1))
    return t[:, :rows]


def backward(weights: MLPWeights, tape: Tape, grad_out: torch.Tensor, rows: Optional[int] = None,
             weight_grads: bool = True, input_grad: bool = False, tag=None
             ) -> tuple[Optional[list], Optional[torch.Tensor]]:
    """Gradients of a loss whose gradient w.r.t. the output is ``grad_out`` (G, B', out).

    Parameters
    ----------
    rows : int, optional
        Use only the first ``rows`` batch rows of the tape (a forward over a larger batch whose
        other rows carry no gradient); ``None``: all.
    weight_grads : bool
        Write the parameter gradients into ``weights.grads`` (fp32) and return that list; after
        :meth:`MLPWeights.keep_bf16_weight_grads` the bf16 ``bmm`` layers' weight gradients go to
        ``weights.gw16`` instead (``weights.adam_grads`` lists where each one is).
    input_grad : bool
        Return ``dL/dx`` (in the compute dtype).
    tag : hashable, optional
        Names the call site: the AMX layers' gradients then go into buffers kept across updates.
    """
    n = len(weights.w)
    gx = None
    top = n - 1
    done = False  # g already holds dL/dz of layer i, its bias gradient written
    if weights.narrow_out_backward:
        g = kernels.dense_elu_backward(weights.lib, _rows(tape.hidden[n - 2], rows), weights.w32[n - 1],
                                       grad_out.float().contiguous(),
                                       (weights.gw32[n - 1], weights.gb32[n - 1], weights.gb32[n - 2])
                                       if weight_grads else None)
        top, done = n - 2, True
    else:
        g = grad_out.to(weights.dtype)
    for i in range(top, -1, -1):
        if i < n - 1 and not done:
            h = _rows(tape.hidden[i], rows)
            if weights.fused_elu:  # g is a fresh bmm output here: overwrite it, bias gradient in the same pass
                g, _ = kernels.elu_backward_(weights._lib, g, h, out=weights.gb32[i] if weight_grads else None)
                done = True
            else:
                g = _act_backward(weights.activation, g, h)
        x = _rows(tape.inputs[i], rows)
        if weight_grads and weights.amx_weight_grad(i, x, g):
            if not done:
                torch.sum(g, 1, keepdim=True, dtype=torch.float32, out=weights.gb32[i])
        elif weight_grads:
            if weights.dtype == torch.bfloat16:  # bf16 bmm copies a transposed strided operand more slowly
                x = x.contiguous()
            if weights.dtype == torch.float32:
                torch.bmm(x.transpose(1, 2), g, out=weights.gw32[i])
            elif weights.bf16_weight_grads:  # kept in bf16 for a reader of adam_grads (the C Adam)
                torch.bmm(x.transpose(1, 2), g, out=weights.gw16[i])
            else:
                weights.grad_into(weights.gw32[i], torch.bmm(x.transpose(1, 2), g))
            if not done:
                torch.sum(g, 1, keepdim=True, dtype=torch.float32, out=weights.gb32[i])
        done = False
        if i > 0 and weights.amx_input_grad(i, g.shape[1]):  # with layer i - 1's ELU backward and bias gradient
            shape = (g.shape[0], g.shape[1], weights.w[i].shape[1])
            g = kernels.amx_linear_t_elu_bwd(weights.amx_lib, g, weights._packed_t(i), _rows(tape.hidden[i - 1], rows),
                                             weights.gb32[i - 1] if weight_grads else None,
                                             weights.buffer(None if tag is None else (tag, "g", i - 1), shape,
                                                            torch.bfloat16))
            done = True
        elif i == 0 and input_grad and 0 in weights.wv and kernels._amx_shape_ok(g.shape[1], g.shape[2]):
            shape = (g.shape[0], g.shape[1], weights.w[0].shape[1])
            gx = kernels.amx_linear_t(weights.amx_lib, g, weights._packed_t(0), weights.w[0].shape[1],
                                      weights.buffer(None if tag is None else (tag, "gx"), shape, torch.bfloat16))
        elif i > 0 or input_grad:
            g_in = torch.bmm(g, weights.w[i].transpose(1, 2))
            if i == 0:
                gx = g_in
            g = g_in
    return (weights.grads if weight_grads else None), gx


def squashed_gaussian_backward(head: HeadTape, g_action: torch.Tensor, g_log_prob: torch.Tensor) -> torch.Tensor:
    """``dL/d out`` (G, B, 2N) for ``L`` with ``dL/d action = g_action`` (G, B, N) and
    ``dL/d log_prob = g_log_prob`` (broadcast to (G, B, 1)), through the tanh, the
    reparameterisation ``u = mean + std eps`` and the log-std clamp."""
    a = head.action
    one_minus_a2 = 1.0 - a.square()
    # d log_prob / d a = 2 a / (1 - a^2 + eps_tanh); d a / d u = 1 - a^2
    g_u = (g_action + g_log_prob * (2.0 * a / (one_minus_a2 + _TANH_EPS))) * one_minus_a2
    g_log_std = (g_u * head.std * head.eps - g_log_prob) * head.in_range
    return torch.cat((g_u, g_log_std), dim=-1)
