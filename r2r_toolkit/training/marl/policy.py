"""What the multi-agent learners' networks see, and the deployable policy file they write.

Local view (actor, and the ``local`` critic): each roller's 12 features of
:func:`~r2r_toolkit.task.local_observation`, with its tension errors (features 3-5) and velocity
error (feature 9) re-expressed as ``symlog(error / unit)`` (the learner's
:class:`~r2r_toolkit.controllers.obs_transform.ObservationTransform`, as ``algo=residual_sac``).
The ``central`` critic sees the line's 7N+1 state (same transform of its error blocks): PPO's value
with the roller's local features and a one-hot of the roller, SAC's Q with every roller's action.

Policy file (``best_policy.npz``, ``last_policy.npz``; :func:`save_policy`, read without pickle by
:class:`~r2r_toolkit.controllers.marl.MARLController`): ``W<i>`` (G, in, out), ``b<i>`` (G, out),
``activation``, ``squash`` (``clip`` for PPO's Gaussian mean, ``tanh`` for SAC's), ``obs_scale`` /
``obs_symlog`` (12,), ``groups`` (1: one network for every roller, any line length; N: one per
roller) and a JSON ``meta``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from r2r_toolkit.controllers.marl import (  # the deployable format lives with its controller
    POLICY_FORMAT,
    TENSION_ERRORS,
    VELOCITY_ERROR,
    local_anchor,
)
from r2r_toolkit.controllers.obs_transform import ObservationTransform
from r2r_toolkit.task import LOCAL_OBS_SIZE, TaskSpec
from r2r_toolkit.training.checkpoint import atomic_write_bytes


def local_transform(spec: TaskSpec, tension_error: Optional[float], velocity_error: Optional[float]) -> ObservationTransform:
    """:class:`ObservationTransform` of the 12 local features: the errors in units ``tension_error``
    [N] and ``velocity_error`` [m/s] under symlog; ``None`` leaves that feature unchanged."""
    scale, mask = np.ones(LOCAL_OBS_SIZE, np.float32), np.zeros(LOCAL_OBS_SIZE, bool)
    for name, unit, rng, idx in (("tension_error", tension_error, spec.T_range, TENSION_ERRORS),
                                 ("velocity_error", velocity_error, spec.v_range, (VELOCITY_ERROR,))):
        if unit is None:
            continue
        unit = float(unit)
        if not (np.isfinite(unit) and unit > 0):
            raise ValueError(f"algo.obs_transform.{name}={unit}: must be a positive number (its unit)")
        scale[list(idx)] = rng / (spec.error_gain * unit)
        mask[list(idx)] = True
    return ObservationTransform(scale, mask)


class Views:
    """The networks' inputs from the lines' observations (torch, float32).

    Parameters
    ----------
    spec : TaskSpec
    n : int
        Rollers per line.
    tension_error, velocity_error : float or None
        Units of the error features (see :func:`local_transform`).
    central : bool
        Whether the critic sees the whole line.
    anchored : bool
        The actor's input is ``[x, anchor(x)]`` (24 features; see :func:`local_anchor`).
    """

    def __init__(self, spec: TaskSpec, n: int, tension_error: Optional[float], velocity_error: Optional[float],
                 central: bool, anchored: bool = False) -> None:
        self.n, self.central, self.anchored = int(n), bool(central), bool(anchored)
        self.error_gain = float(spec.error_gain)
        self.local_tf = local_transform(spec, tension_error, velocity_error)
        self.state_tf = ObservationTransform.for_task(spec, n, tension_error, velocity_error)
        self.eye = torch.eye(self.n)

    def actor(self, local: torch.Tensor) -> torch.Tensor:
        """(..., N, 12) transformed local features; anchored: (..., N, 24), the anchor's after them."""
        x = self.local_tf(local)
        if not self.anchored:
            return x
        return torch.cat([x, self.local_tf(local_anchor(local, self.error_gain))], -1)

    def critic(self, local: torch.Tensor, state: torch.Tensor, actions: Optional[torch.Tensor] = None) -> torch.Tensor:
        """The critic's input. Local: (..., N, F), the roller's local features (+ its own action).
        Central, with ``actions`` (SAC): (..., 7N+1+N), the line's state and every roller's action
        (one input per line); without (PPO's value): (..., N, F), local features, state and one-hot."""
        x = self.local_tf(local)
        if not self.central:
            return x if actions is None else torch.cat([x, actions[..., None]], -1)
        if actions is not None:
            return torch.cat([self.state_tf(state), actions], -1)
        lead = x.shape[:-1]
        parts = [x, self.state_tf(state)[..., None, :].expand(*lead, state.shape[-1]), self.eye.expand(*lead, self.n)]
        if actions is not None:
            parts.append(actions[..., None, :].expand(*lead, self.n))
        return torch.cat(parts, -1)

    def critic_dim(self, with_actions: bool) -> int:
        if not self.central:
            return LOCAL_OBS_SIZE + int(with_actions)
        if with_actions:
            return 7 * self.n + 1 + self.n
        return LOCAL_OBS_SIZE + 7 * self.n + 1 + self.n


def save_policy(path: Path, mlp: Any, squash: str, transform: ObservationTransform, meta: dict,
                anchor_gain: Optional[float] = None) -> Path:
    """Atomically write a deterministic per-roller policy (the actor's mean head) as ``.npz``;
    ``anchor_gain``: the actor is anchored (:func:`local_anchor` with that error gain)."""
    import io

    arrays: dict[str, np.ndarray] = {"anchor_gain": np.asarray(np.nan if anchor_gain is None else float(anchor_gain)),"activation": np.asarray(mlp.activation), "squash": np.asarray(squash),
                                     "groups": np.asarray(mlp.groups), "n_layers": np.asarray(len(mlp.weights)),
                                     "format": np.asarray(POLICY_FORMAT), "meta": np.asarray(json.dumps(meta)),
                                     **transform.arrays()}
    for i, (w, b) in enumerate(zip(mlp.weights, mlp.biases, strict=True)):
        w, b = w.detach().numpy().astype(np.float32), b.detach().numpy().astype(np.float32)
        if i == len(mlp.weights) - 1:
            w, b = w[..., :1], b[..., :1]
        arrays[f"W{i}"], arrays[f"b{i}"] = w, b
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())
