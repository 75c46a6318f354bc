"""The paper's action path: EMA filter, process noise, residual or absolute torque.

Pure arithmetic, so the numpy core and the batched torch task call the same function.
"""

from __future__ import annotations

from typing import Any

from r2r_toolkit.task.spec import TaskSpec


def apply_action(spec: TaskSpec, a: Any, a_filt_old: Any, a_prev_raw: Any, w: Any, u_ff: Any
                 ) -> tuple[Any, Any, Any, Any]:
    """Map normalised actions (B, N) in [-1, 1] to torques for one control period.

    Parameters
    ----------
    spec : TaskSpec
    a : array (B, N)
        Policy actions a_t (already checked and clipped).
    a_filt_old, a_prev_raw : array (B, N)
        The filter state a~_{t-1} and the previous raw action a_{t-1}.
    w : array (B, N)
        This step's noise on the normalised action.
    u_ff : array (B, N)
        Feed-forward torque of the reference in force [N m].

    Returns
    -------
    a_filt : array (B, N)
        New filter state a~_t = beta a_in + (1 - beta) a~_{t-1}.
    torque : array (B, N)
        Applied torque [N m]: u_scale (a~_t [+ w]) [+ u_ff].
    u, u_prev : array (B, N)
        The signal of the reward's effort and smoothness terms at t and t-1
        (``reward.effort_signal``: the filtered or the raw action).
    """
    a_in = a + w if spec.noise_on == "action" else a
    a_filt = spec.ema_beta * a_in + (1.0 - spec.ema_beta) * a_filt_old
    applied = a_filt + w if spec.noise_on == "torque" else a_filt
    torque = spec.u_scale * applied
    if spec.action_mode == "residual":
        torque = torque + u_ff
    if spec.reward.effort_signal == "smoothed":
        return a_filt, torque, a_filt, a_filt_old
    return a_filt, torque, a, a_prev_raw
