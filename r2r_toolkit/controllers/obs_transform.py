"""A learner-owned view of the paper's observation: the tracking errors in useful units.

The task's observation (:func:`r2r_toolkit.task.observation.centralised_observation`) scales
every feature by a fixed range: a tension error e_T = (T_ref - T) / 40 N and a velocity error
e_v = (v_ref - v) / 0.02 m/s. A good controller holds the tension within a few mN, so the
features it must act on are ~1e-4: a network has to grow its input weights by 1e3-1e4 before it
can act on them, and Adam's steps on those weights are proportional to the same tiny inputs.

:class:`ObservationTransform` re-expresses the two error blocks in a chosen unit and compresses
them with ``symlog(x) = sign(x) log(1 + |x|)``, linear for |x| << 1 and logarithmic for the
newton-sized errors of a reference step::

    e_T' = symlog((T_ref - T) / tension_error)       tension_error [N], e.g. 0.05
    e_v' = symlog((v_ref - v) / velocity_error)      velocity_error [m/s], e.g. 1e-4

Every other feature passes unchanged, unless ``keep`` names the feature blocks the networks see:
the others are then multiplied by 0 (the networks get a constant 0 there). ``keep=[tension_error,
velocity_error, prev_action]`` makes the learned residual a function of the tracking errors and the
actuator's filter state alone, as a fixed-gain feedback is, instead of also of the absolute
tensions, speeds, references and the episode's progress. The transform belongs to the learner (its networks see
``transform(obs)``); the environment, the observation it returns, the reward and the metrics
are the task's own. A saved actor carries the transform (``obs_scale``, ``obs_symlog`` arrays
in ``actor.npz``), so a deployed policy is still a function of the task's observation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

#: The 7N+1 observation's blocks, in order (``progress`` is the one last feature).
OBS_BLOCKS = ("tension", "velocity", "tension_ref", "velocity_ref", "tension_error", "velocity_error",
              "prev_action", "progress")


def symlog(x):
    """``sign(x) log(1 + |x|)`` for numpy arrays or torch tensors."""
    if isinstance(x, np.ndarray):
        return np.sign(x) * np.log1p(np.abs(x))
    return x.sign() * x.abs().log1p()


@dataclass(frozen=True)
class ObservationTransform:
    """Feature-wise ``x' = symlog(scale x)`` where ``mask``, ``scale x`` elsewhere.

    Parameters
    ----------
    scale : array (obs_dim,)
        Multiplier of each observation feature.
    mask : array (obs_dim,) of bool
        Features that are compressed with symlog after scaling.
    """

    scale: np.ndarray
    mask: np.ndarray

    @classmethod
    def for_task(cls, spec, n: int, tension_error: Optional[float] = None,
                 velocity_error: Optional[float] = None, keep: Optional[Sequence[str]] = None) -> ObservationTransform:
        """The error blocks of the 7N+1 observation in units ``tension_error`` [N] and
        ``velocity_error`` [m/s] (``None``: that block unchanged); only the blocks ``keep``
        (names from :data:`OBS_BLOCKS`; ``None``: all) seen by the networks.

        Raises
        ------
        ValueError
            One line naming the value when a unit is not a positive finite number, or a block
            name that is not one of :data:`OBS_BLOCKS`.
        """
        obs_dim = 7 * n + 1
        scale, mask = np.ones(obs_dim, np.float32), np.zeros(obs_dim, bool)
        if keep is not None:
            keep = [str(k) for k in keep]
            bad = [k for k in keep if k not in OBS_BLOCKS]
            if bad or not keep:
                raise ValueError(f"obs_transform.keep={keep}: must be one or more of {', '.join(OBS_BLOCKS)}")
            for b, name in enumerate(OBS_BLOCKS):
                if name not in keep:
                    scale[b * n:(b + 1) * n if name != "progress" else obs_dim] = 0.0
        for name, unit, rng, block in (("tension_error", tension_error, spec.T_range, 4),
                                       ("velocity_error", velocity_error, spec.v_range, 5)):
            if unit is None:
                continue
            unit = float(unit)
            if not (np.isfinite(unit) and unit > 0):
                raise ValueError(f"obs_transform.{name}={unit}: must be a positive number (its unit)")
            sl = slice(block * n, (block + 1) * n)
            scale[sl] = rng / (spec.error_gain * unit)
            mask[sl] = True
        return cls(scale, mask)

    @property
    def is_identity(self) -> bool:
        return bool(np.all(self.scale == 1.0) and not self.mask.any())

    def __call__(self, obs):
        """Transform observations (..., obs_dim): numpy float32 in, float32 out (torch likewise)."""
        if isinstance(obs, np.ndarray):
            x = obs * self.scale
            return np.where(self.mask, symlog(x), x).astype(np.float32)
        import torch

        scale = torch.as_tensor(self.scale, dtype=obs.dtype)
        mask = torch.as_tensor(self.mask)
        x = obs * scale
        return torch.where(mask, symlog(x), x)

    def arrays(self) -> dict[str, np.ndarray]:
        """What an ``actor.npz`` stores for it."""
        return {"obs_scale": self.scale.astype(np.float32), "obs_symlog": self.mask.astype(bool)}

    @classmethod
    def from_arrays(cls, d) -> Optional[ObservationTransform]:
        """The transform an ``actor.npz`` holds, or ``None`` where it holds none."""
        if "obs_scale" not in d:
            return None
        return cls(np.asarray(d["obs_scale"], np.float32), np.asarray(d["obs_symlog"], bool))


def reference_anchor(n: int) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """``(src, dst, zero)`` feature indices that put a 7N+1 observation on its reference.

    The anchor of an observation has T := T_ref, v := v_ref, both error blocks and the previous
    action a~ zero; references and progress are kept. An anchored actor outputs
    ``m(s) - m(anchor(s))``: exactly zero residual (the feed-forward torque, which holds the
    equilibrium exactly) whenever the line is on its reference, for any reference. The features
    it moves are untouched by :class:`ObservationTransform`, and the ones it zeroes map 0 to 0,
    so the anchor commutes with the transform.
    """
    T, v, Tr, vr = (tuple(range(b * n, (b + 1) * n)) for b in range(4))
    return Tr + vr, T + v, tuple(range(4 * n, 7 * n))


def anchor_numpy(x: np.ndarray, anchor) -> np.ndarray:
    """:func:`reference_anchor`'s map on numpy observations (..., 7N+1)."""
    src, dst, zero = (list(a) for a in anchor)
    y = np.array(x, copy=True)
    y[..., dst] = x[..., src]
    y[..., zero] = 0.0
    return y
