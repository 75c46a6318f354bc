"""The paper's reward (Eq. 4), line-wide and per roller (numpy arrays or torch tensors alike)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2r_toolkit.task import xp
from r2r_toolkit.task.spec import RewardSpec


@dataclass
class RewardTerms:
    """Per-roller terms of one step, each of shape (B, N), and the success flags."""

    sq_tension_error: np.ndarray  # (T - T_ref)^2          [N^2]
    sq_velocity_error: np.ndarray  # (v - v_ref)^2         [(m/s)^2]
    effort: np.ndarray  # u^2 (normalised)
    smoothness: np.ndarray  # (u_t - u_{t-1})^2 (normalised)
    violation: np.ndarray  # V(T_i): [N] (hinge) or 0/1 (count)
    success: np.ndarray  # |T - T_ref| < tol_T and |v - v_ref| < tol_v, per roller (bool)


def reward_terms(spec: RewardSpec, T, v, T_ref, v_ref, u, u_prev) -> RewardTerms:
    """Evaluate each term of Eq. 4 per roller for a batch of shape (B, N) (arrays or tensors)."""
    eT, ev = T - T_ref, v - v_ref
    lo, hi = spec.tension_bounds
    outside = (lo - T).clip(min=0.0) + (T - hi).clip(min=0.0)
    viol = outside if spec.violation == "hinge" else xp.as_float(outside > 0, T)
    success = (abs(eT) < spec.success_tension) & (abs(ev) < spec.success_velocity)
    return RewardTerms(eT**2, ev**2, u**2, (u - u_prev) ** 2, viol, success)


def line_reward(spec: RewardSpec, t: RewardTerms) -> np.ndarray:
    """The paper's line-wide reward, shape (B,): MSEs over sections, squared norms summed."""
    r = (
        -spec.w_T * t.sq_tension_error.mean(-1)
        - spec.w_v * t.sq_velocity_error.mean(-1)
        - spec.w_c * t.effort.sum(-1)
        - spec.w_s * t.smoothness.sum(-1)
        - spec.w_viol * t.violation.sum(-1)
        + spec.w_succ * t.success.all(-1)
    )
    return spec.scale * r


def max_return(spec) -> float:
    """The largest return an episode of ``spec`` (a TaskSpec) can have: a success at every step, no penalty."""
    r = spec.reward
    return float(spec.max_steps * r.scale * max(r.w_succ, 0.0))


REWARD_TERM_NAMES = ("tension", "velocity", "effort", "smoothness", "violation", "success")


def reward_contributions(spec: RewardSpec, t: RewardTerms) -> np.ndarray:
    """Each term's signed share of :func:`line_reward`, shape (B, 6) in the order of
    :data:`REWARD_TERM_NAMES`; a row sums to the line reward."""
    parts = [-spec.w_T * t.sq_tension_error.mean(-1), -spec.w_v * t.sq_velocity_error.mean(-1),
             -spec.w_c * t.effort.sum(-1), -spec.w_s * t.smoothness.sum(-1),
             -spec.w_viol * t.violation.sum(-1), spec.w_succ * t.success.all(-1)]
    return spec.scale * np.stack([np.asarray(p, dtype=np.float64) for p in parts], axis=-1)


def local_reward(spec: RewardSpec, t: RewardTerms) -> np.ndarray:
    """Each roller's own share of Eq. 4, shape (B, N): its span's errors, effort and success."""
    r = (
        -spec.w_T * t.sq_tension_error
        - spec.w_v * t.sq_velocity_error
        - spec.w_c * t.effort
        - spec.w_s * t.smoothness
        - spec.w_viol * t.violation
        + spec.w_succ * t.success
    )
    return spec.scale * r
