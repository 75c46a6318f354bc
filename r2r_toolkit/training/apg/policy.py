"""The actor that analytic policy gradients train: an anchored residual on the feed-forward.

``a(s) = tanh(m(x) - m(anchor(x)))``, ``x`` the learner's view of the observation
(:class:`~r2r_toolkit.controllers.obs_transform.ObservationTransform`), ``anchor(x)`` the same
observation put on its reference (:func:`~r2r_toolkit.controllers.obs_transform.reference_anchor`).
On the reference the action is exactly zero (the feed-forward torque), for any weights, so the
first policy is the feed-forward, as the paper's SAC starts. Saved as the numpy actor every
learned controller of the toolkit loads (:class:`~r2r_toolkit.controllers.numpy_actor.NumpyActor`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from torch import nn

from r2r_toolkit.controllers.obs_transform import ObservationTransform, reference_anchor


class AnchoredActor(nn.Module):
    """Deterministic MLP actor with ELU hidden layers, anchored on the reference.

    Parameters
    ----------
    obs_dim, n_act : int
        7N+1 and N.
    net_arch : sequence of int
        Hidden widths.
    transform : ObservationTransform
        The networks' view of the observation (carried by the saved actor).
    out_scale : float
        Gain of the output layer's orthogonal initialisation; 0: zero output weights, so the first
        policy is exactly the feed-forward everywhere (the gradient reaches the hidden layers from
        the first update on, through the output weights).
    generator : torch.Generator
        Draws the initial weights (the run's seed).
    out_gain : float
        Actions are ``clip(out_gain tanh(z), -1, 1)``: above 1 the bounds are reached at a finite
        ``z`` with a non-vanishing gradient up to them (a tanh alone reaches 0.99 only at z = 2.6,
        where its slope is 0.02, so a squashed actor saturates less than the LQR does in a step).
    linear_path : bool
        Add a linear map of the scaled errors (before the symlog), zero at the start, to the
        pre-tanh output: ``z = m(x) - m(anchor(x)) + L (s - anchor(s))``, ``s = scale * obs``. It
        gives the actor a fixed-gain feedback of the errors in their own units, as the LQR is,
        beside the network's compressed view of them.
    """

    def __init__(self, obs_dim: int, n_act: int, net_arch: Sequence[int], transform: ObservationTransform,
                 out_scale: float, generator: torch.Generator, out_gain: float = 1.0,
                 linear_path: bool = False) -> None:
        super().__init__()
        self.out_gain = float(out_gain)
        sizes = [obs_dim, *[int(w) for w in net_arch], n_act]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True))
        for i, lin in enumerate(self.layers):
            last = i == len(self.layers) - 1
            if last and out_scale == 0:
                nn.init.zeros_(lin.weight)  # the first policy is exactly the feed-forward
            else:
                nn.init.orthogonal_(lin.weight, gain=out_scale if last else float(np.sqrt(2.0)), generator=generator)
            nn.init.zeros_(lin.bias)
        self.transform = transform
        self.linear = nn.Linear(obs_dim, n_act, bias=False) if linear_path else None
        if self.linear is not None:
            nn.init.zeros_(self.linear.weight)  # the first policy stays the feed-forward
            self.register_buffer("_scale", torch.as_tensor(transform.scale, dtype=torch.float32), persistent=False)
        n = n_act
        src, dst, zero = reference_anchor(n)
        self.anchor = (src, dst, zero)
        self._src, self._dst, self._zero = (torch.as_tensor(list(a), dtype=torch.long) for a in (src, dst, zero))

    def set_linear_units(self, scale: np.ndarray) -> None:
        """The linear path's feature multipliers (obs_dim,), in place of the networks' (its units).

        The saved ``W_linear`` is expressed on the networks' multipliers (what the numpy actor
        applies), so a feature must be zero in both or in neither."""
        if self.linear is None:
            raise ValueError("set_linear_units: the actor has no linear path")
        scale = np.asarray(scale, dtype=np.float32)
        if scale.shape != self.transform.scale.shape or np.any((scale == 0) != (self.transform.scale == 0)):
            raise ValueError(f"linear units: shape {scale.shape} or zero pattern differs from the networks' view")
        self._scale = torch.as_tensor(scale)

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        """Pre-tanh output on transformed inputs (B, obs_dim)."""
        for lin in self.layers[:-1]:
            x = torch.nn.functional.elu(lin(x))
        return self.layers[-1](x)

    def _anchored(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` (B, obs_dim) put on its reference (:func:`reference_anchor`)."""
        y = x.clone()
        y[:, self._dst] = x[:, self._src]
        y[:, self._zero] = 0.0
        return y

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions (B, N) in (-1, 1) for observations (B, obs_dim)."""
        x = self.transform(obs)  # differentiable in torch
        out = self.mean(torch.cat((x, self._anchored(x))))
        B = x.shape[0]
        z = out[:B] - out[B:]
        if self.linear is not None:
            d = obs * self._scale.to(obs.dtype)  # the scaled errors, not compressed
            z = z + self.linear(d - self._anchored(d))
        y = torch.tanh(z)
        return y if self.out_gain == 1.0 else (self.out_gain * y).clamp(-1.0, 1.0)

    def load_numpy_weights(self, weights) -> None:
        """Set the weights from the arrays of an ``actor.npz`` that :meth:`numpy_weights` wrote.

        Raises ``ValueError`` (one line) when the arrays do not fit this actor: its layer sizes, its
        linear path, its output gain or its observation transform."""
        n_layers = int(np.asarray(weights.get("n_layers", -1)))
        if n_layers != len(self.layers) or str(np.asarray(weights.get("activation", ""))) != "ELU":
            raise ValueError(f"{n_layers} layers of {np.asarray(weights.get('activation', '?'))}, the actor has "
                             f"{len(self.layers)} of ELU")
        for i, lin in enumerate(self.layers):
            W = np.asarray(weights[f"W{i}"])
            if W.shape != tuple(lin.weight.shape[::-1]):
                raise ValueError(f"layer {i} is {W.shape[0]} x {W.shape[1]}, the actor's is "
                                 f"{lin.weight.shape[1]} x {lin.weight.shape[0]} (algo.net_arch)")
        if ("W_linear" in weights) != (self.linear is not None):
            raise ValueError(f"{'a' if 'W_linear' in weights else 'no'} linear path, the actor has "
                             f"{'one' if self.linear is not None else 'none'} (algo.linear_path)")
        gain = float(np.asarray(weights.get("out_gain", 1.0)))
        if gain != self.out_gain:
            raise ValueError(f"out_gain {gain:g}, the actor's is {self.out_gain:g} (algo.out_gain)")
        mine = self.transform.arrays()
        for k, v in mine.items():
            if k not in weights or not np.array_equal(np.asarray(weights[k]), np.asarray(v)):
                raise ValueError(f"observation transform {k} differs from the actor's (algo.obs_transform)")
        with torch.no_grad():
            for i, lin in enumerate(self.layers):
                lin.weight.copy_(torch.as_tensor(np.asarray(weights[f"W{i}"]).T, dtype=lin.weight.dtype))
                lin.bias.copy_(torch.as_tensor(np.asarray(weights[f"b{i}"]), dtype=lin.bias.dtype))
            if self.linear is not None:
                net = np.asarray(self.transform.scale, dtype=np.float64)
                ratio = np.divide(self._scale.cpu().numpy().astype(np.float64), net, out=np.zeros_like(net),
                                  where=net != 0)
                W = np.asarray(weights["W_linear"], dtype=np.float64).T  # (N, obs) on the networks' multipliers
                own = np.divide(W, ratio, out=np.zeros_like(W), where=ratio != 0)
                self.linear.weight.copy_(torch.as_tensor(own, dtype=self.linear.weight.dtype))

    def numpy_weights(self) -> dict[str, np.ndarray]:
        """The arrays of an ``actor.npz`` (:class:`~r2r_toolkit.controllers.numpy_actor.NumpyActor`)."""
        out: dict[str, np.ndarray] = {"activation": np.asarray("ELU"), "n_layers": np.asarray(len(self.layers))}
        for i, lin in enumerate(self.layers):
            out[f"W{i}"] = lin.weight.detach().cpu().numpy().T.astype(np.float32)
            out[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
        out.update(self.transform.arrays())
        if self.linear is not None:
            net = np.asarray(self.transform.scale, dtype=np.float64)
            ratio = np.divide(self._scale.cpu().numpy().astype(np.float64), net, out=np.zeros_like(net), where=net != 0)
            # on the networks' multipliers, which the numpy actor applies: W (s_lin x) = (W diag(s_lin / s_net)) (s_net x)
            out["W_linear"] = (self.linear.weight.detach().cpu().numpy().astype(np.float64) * ratio).T.astype(np.float32)
        out["out_gain"] = np.asarray(self.out_gain, dtype=np.float64)
        out["anchor_src"], out["anchor_dst"], out["anchor_zero"] = (np.asarray(a, dtype=np.int64) for a in self.anchor)
        return out
