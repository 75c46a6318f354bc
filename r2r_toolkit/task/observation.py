"""The paper's observation (Eq. 2 of Sec. 2.3.1): 7N + 1 normalised features.

Written once for numpy arrays and torch tensors (:mod:`r2r_toolkit.task.xp`): the numpy core
and the batched torch line both call these functions.
"""

from __future__ import annotations

from typing import Any

from r2r_toolkit.task import xp
from r2r_toolkit.task.spec import TaskSpec


def observation_size(n: int) -> int:
    """7N + 1."""
    return 7 * n + 1


def centralised_observation(spec: TaskSpec, T, v, T_ref, v_ref, prev_action, progress) -> Any:
    """Stack ``[T, v, T_ref, v_ref, e_T, e_v, a~_{t-1}, phi]`` for a batch.

    Parameters
    ----------
    T, v, T_ref, v_ref : array or tensor (B, N)
        Tensions [N], velocities [m/s] and their references (numpy arrays or torch tensors).
    prev_action : array (B, N)
        The previous filtered normalised action a~_{t-1} (the EMA state).
    progress : array (B,)
        Episode progress phi = k / max_steps in [0, 1].

    Returns
    -------
    array (B, 7N + 1), float32
        e_T = error_gain (T_ref - T) / T_range and e_v = error_gain (v_ref - v) / v_range; the
        rest is (x - nominal) / range. Clipped to +-obs_clip and free of NaN.
    """
    s = spec
    parts = [
        (T - s.T_nominal) / s.T_range,
        (v - s.v_nominal) / s.v_range,
        (T_ref - s.T_nominal) / s.T_range,
        (v_ref - s.v_nominal) / s.v_range,
        s.error_gain * (T_ref - T) / s.T_range,
        s.error_gain * (v_ref - v) / s.v_range,
        prev_action,
        xp.column(progress, T),
    ]
    return xp.clean_float32(xp.cat(parts, T), s.obs_clip)


def local_observation(obs: Any, n: int) -> Any:
    """Per-roller views of centralised observations.

    Roller i sees the tensions and tension errors of spans i-1, i, i+1 (zero where a span does
    not exist), its own velocity, references, velocity error and previous action, and progress:
    12 features.

    Parameters
    ----------
    obs : array or tensor (B, 7N + 1), float32

    Returns
    -------
    array or tensor (B, N, 12), float32
    """
    B = obs.shape[0]
    blocks = obs[:, : 7 * n].reshape(B, 7, n)
    T, v, Tr, vr, eT, ev, a = (blocks[:, j] for j in range(7))
    pad = xp.zeros_column(obs)
    Tp = xp.cat([pad, T, pad], obs)
    ep = xp.cat([pad, eT, pad], obs)
    feats = [Tp[:, :-2], T, Tp[:, 2:], ep[:, :-2], eT, ep[:, 2:], v, Tr, vr, ev, a,
             xp.repeat_column(obs[:, -1:], n)]
    return xp.stack(feats, obs)


LOCAL_OBS_SIZE = 12
