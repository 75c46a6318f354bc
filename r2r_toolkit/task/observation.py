"""The paper's observation (Eq. 2 of Sec. 2.3.1): 7N + 1 normalised features."""

from __future__ import annotations

import numpy as np

from r2r_toolkit.task.spec import TaskSpec


def observation_size(n: int) -> int:
    """7N + 1."""
    return 7 * n + 1


def centralised_observation(spec: TaskSpec, T, v, T_ref, v_ref, prev_action, progress) -> np.ndarray:
    """Stack ``[T, v, T_ref, v_ref, e_T, e_v, a~_{t-1}, phi]`` for a batch.

    Parameters
    ----------
    T, v, T_ref, v_ref : array (B, N)
        Tensions [N], velocities [m/s] and their references.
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
        np.asarray(progress)[..., None],
    ]
    obs = np.concatenate(parts, axis=-1)
    obs = np.nan_to_num(obs, nan=0.0, posinf=s.obs_clip, neginf=-s.obs_clip)
    return np.clip(obs, -s.obs_clip, s.obs_clip).astype(np.float32)


def local_observation(obs: np.ndarray, n: int) -> np.ndarray:
    """Per-roller views of centralised observations.

    Roller i sees the tensions and tension errors of spans i-1, i, i+1 (zero where a span does
    not exist), its own velocity, references, velocity error and previous action, and progress:
    12 features.

    Parameters
    ----------
    obs : array (B, 7N + 1)
    Returns
    -------
    array (B, N, 12), float32
    """
    B = obs.shape[0]
    blocks = obs[:, : 7 * n].reshape(B, 7, n)
    T, v, Tr, vr, eT, ev, a = (blocks[:, j] for j in range(7))
    pad = np.zeros((B, 1), dtype=obs.dtype)
    Tp = np.concatenate([pad, T, pad], axis=1)
    ep = np.concatenate([pad, eT, pad], axis=1)
    feats = [Tp[:, :-2], T, Tp[:, 2:], ep[:, :-2], eT, ep[:, 2:], v, Tr, vr, ev, a,
             np.repeat(obs[:, -1:], n, axis=1)]
    return np.stack(feats, axis=-1).astype(np.float32)


LOCAL_OBS_SIZE = 12
