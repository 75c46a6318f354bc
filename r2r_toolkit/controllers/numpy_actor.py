"""A learned policy's deterministic actor as a few numpy matrix products (no torch at run time).

What ``r2r export`` writes (``actor.npz``), what fast SAC runs save and what the zoo ships.
"""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np

from r2r_toolkit.controllers.obs_transform import ObservationTransform, anchor_numpy


class NumpyActor:
    """The deterministic actor as a few numpy matrix products (no torch needed).

    Parameters
    ----------
    weights : mapping
        As :func:`r2r_toolkit.training.export.numpy_weights` returns or an ``actor.npz`` holds.
    """

    def __init__(self, weights) -> None:
        n = int(weights["n_layers"])
        self.W = [np.asarray(weights[f"W{i}"], dtype=np.float32) for i in range(n)]
        self.b = [np.asarray(weights[f"b{i}"], dtype=np.float32) for i in range(n)]
        self.activation = str(weights["activation"])
        # a learner's fixed view of the observation (see r2r_toolkit.controllers.obs_transform)
        self.transform = ObservationTransform.from_arrays(weights)
        # an anchored actor (fast SAC ``anchor``): mean(s) - mean(anchor(s))
        self.anchor = (tuple(int(i) for i in weights["anchor_src"]), tuple(int(i) for i in weights["anchor_dst"]),
                       tuple(int(i) for i in weights["anchor_zero"])) if "anchor_src" in weights else None
        # actions clip(out_gain tanh(m), -1, 1): a gain above 1 lets the actor reach the bounds (apg)
        self.out_gain = float(np.asarray(weights["out_gain"])) if "out_gain" in weights else 1.0
        # a linear path on the scaled, uncompressed observation (apg ``linear_path``), anchored like the network
        self.W_linear = np.asarray(weights["W_linear"], dtype=np.float32) if "W_linear" in weights else None
        # what the residual is added to where it is not the feed-forward (r2r_toolkit.controllers.residual_base)
        self.base_arrays = {k: np.asarray(weights[k]) for k in ("base", "base_settings", "residual_scale")
                            if k in weights}

    @classmethod
    def load(cls, path: Union[str, Path]) -> NumpyActor:
        with np.load(path) as data:
            return cls({k: data[k] for k in data.files})

    def _act(self, x: np.ndarray) -> np.ndarray:
        if self.activation == "ELU":
            return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
        if self.activation == "ReLU":
            return np.maximum(x, 0)
        return np.tanh(x)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (B, N) in [-1, 1] for observations (B, 7N+1) (or one (7N+1,) -> (N,))."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x
        raw = x
        if self.transform is not None:
            x = self.transform(x)
        m = self.mean(x)
        if self.anchor is not None:
            m = m - self.mean(anchor_numpy(x, self.anchor))
        if self.W_linear is not None:
            s = raw * self.transform.scale if self.transform is not None else raw
            m = m + ((s - anchor_numpy(s, self.anchor)) if self.anchor is not None else s) @ self.W_linear
        y = np.tanh(m)
        if self.out_gain != 1.0:
            y = np.clip(self.out_gain * y, -1.0, 1.0)
        return y[0] if single else y

    def mean(self, x: np.ndarray) -> np.ndarray:
        """The network's pre-tanh mean on (already transformed) inputs (B, in)."""
        for W, b in zip(self.W[:-1], self.b[:-1], strict=True):
            x = self._act(x @ W + b)
        return x @ self.W[-1] + self.b[-1]
