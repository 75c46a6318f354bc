"""The few array operations the MDP needs, for numpy arrays and torch tensors alike.

The task's per-step functions (observation, reward terms, termination) are written once over
these, so the numpy core and the batched torch line run the same code (as the plant's
:mod:`r2r_toolkit.plant.dynamics` does). Torch is imported only when a tensor is passed.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


def is_numpy(x: Any) -> bool:
    return isinstance(x, (np.ndarray, np.generic, float, int))


def cat(parts: Sequence[Any], like: Any) -> Any:
    """Concatenate along the last axis."""
    if is_numpy(like):
        return np.concatenate(parts, axis=-1)
    import torch

    return torch.cat(list(parts), dim=-1)


def stack(parts: Sequence[Any], like: Any) -> Any:
    """Stack along a new last axis."""
    if is_numpy(like):
        return np.stack(parts, axis=-1)
    import torch

    return torch.stack(list(parts), dim=-1)


def clean_float32(x: Any, clip: float) -> Any:
    """NaN -> 0, +-inf and everything beyond -> +-clip, as float32."""
    if is_numpy(x):
        return np.clip(np.nan_to_num(x, nan=0.0, posinf=clip, neginf=-clip), -clip, clip).astype(np.float32)
    import torch

    return torch.nan_to_num(x, nan=0.0, posinf=clip, neginf=-clip).clamp(-clip, clip).to(torch.float32)


def as_float(mask: Any, like: Any) -> Any:
    """A boolean array as 0/1 in the floating type of ``like``."""
    if is_numpy(like):
        return mask.astype(np.float64)
    return mask.to(like.dtype)


def column(x: Any, like: Any) -> Any:
    """A (B,) array as a (B, 1) column in the type of ``like``."""
    if is_numpy(like):
        return np.asarray(x, dtype=np.float64)[..., None]
    return x[..., None].to(like.dtype)


def zeros_column(like: Any) -> Any:
    """Zeros of shape (B, 1) in the type of ``like`` (B, ...)."""
    if is_numpy(like):
        return np.zeros((like.shape[0], 1), dtype=like.dtype)
    return like.new_zeros((like.shape[0], 1))


def repeat_column(col: Any, n: int) -> Any:
    """(B, 1) -> (B, n)."""
    if is_numpy(col):
        return np.repeat(col, n, axis=1)
    return col.expand(col.shape[0], n)


def all_finite(T: Any, v: Any) -> Any:
    """Per row (B,): every entry of T and v (B, N) finite."""
    if is_numpy(T):
        return np.isfinite(T).all(-1) & np.isfinite(v).all(-1)
    import torch

    return torch.isfinite(T).all(-1) & torch.isfinite(v).all(-1)


def termination_codes(any_bad_T: Any, any_bad_v: Any, finite: Any) -> Any:
    """0 (none), 2 (tension limit), 3 (velocity limit), 1 (non-finite state), per row (int64)."""
    if is_numpy(finite):
        code = np.zeros(finite.shape, dtype=np.int64)
        code[any_bad_T] = 2
        code[any_bad_v] = 3
        code[~finite] = 1
        return code
    import torch

    code = torch.zeros(finite.shape, dtype=torch.long, device=finite.device)
    code = torch.where(any_bad_T, 2, code)
    code = torch.where(any_bad_v, 3, code)
    return torch.where(finite, code, 1)
