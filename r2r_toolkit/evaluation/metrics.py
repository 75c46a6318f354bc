"""Scalar metrics of recorded episodes (docs/evaluation.md defines each one; SI units).

Convention (the env's reward convention): the error of step k is the state *after* step k
against the reference in force *during* step k, e_k = T(t_{k+1}) - T_ref[k], k = 0..K-1.
Response-shape metrics (rise, settling, overshoot) use the sampled signal y(t_k) = T(k dt),
k = 0..K, with linear interpolation between samples for threshold crossings.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from r2r_toolkit.config.schema import SETTLING_BANDS, MetricWindowSchema
from r2r_toolkit.evaluation.rollout import Trajectories

POOLED_KEYS = ("tension_mae", "tension_rmse", "velocity_mae", "velocity_rmse", "episode_reward",
               "control_smoothness")
STEP_KEYS = ("step_mae", "step_rmse", "rise_time", "settling_time", "overshoot_pct",
             "adjacent_max_deviation", "adjacent_settling_time")
#: per-section metrics, one column each as ``<key>_s<i>`` (1-based section i)
SECTION_KEYS = ("tension_mae", "steady_state_error", "settling_time", "min_tension", "max_tension")
#: the windows and bands of the metrics when a case does not set them (``case.metrics``)
DEFAULT_WINDOWS = dataclasses.asdict(MetricWindowSchema())


def mae(e: np.ndarray) -> float:
    """Mean absolute value of the finite entries."""
    return float(np.nanmean(np.abs(e)))


def rmse(e: np.ndarray) -> float:
    """Root mean square of the finite entries."""
    return float(np.sqrt(np.nanmean(np.square(e))))


def _crossing_time(t: np.ndarray, y: np.ndarray, level: float, start: int) -> float:
    """First time at or after sample ``start`` that ``y`` reaches ``level`` (rising), interpolated."""
    above = np.flatnonzero(y[start:] >= level)
    if above.size == 0:
        return float("nan")
    j = start + int(above[0])
    if j == start or y[j] == y[j - 1]:
        return float(t[j])
    return float(t[j - 1] + (level - y[j - 1]) / (y[j] - y[j - 1]) * (t[j] - t[j - 1]))


def rise_time(t: np.ndarray, y: np.ndarray, y0: float, y1: float, t_step: float = 0.0,
              low: float = 0.1, high: float = 0.9) -> float:
    """Time [s] from the first crossing of y0 + low (y1 - y0) to that of y0 + high (y1 - y0).

    Parameters
    ----------
    t, y : array (M,)
        Sample times [s] and response.
    y0, y1 : float
        Value before and target after the step.
    t_step : float
        Time of the step [s]; crossings are searched from there on.
    low, high : float
        Fractions of the step (0.1 and 0.9 for the 10-90 % rise time).

    Returns
    -------
    float
        NaN when the response never reaches ``high`` of the step.
    """
    sign = 1.0 if y1 >= y0 else -1.0
    z = sign * (np.asarray(y, float) - y0)
    size = abs(y1 - y0)
    start = int(np.searchsorted(t, t_step - 1e-12))
    return _crossing_time(t, z, high * size, start) - _crossing_time(t, z, low * size, start)


def settling_time(t: np.ndarray, y: np.ndarray, target, band: float, t_step: float = 0.0) -> float:
    """Time [s] after ``t_step`` from which |y - target| <= band holds for every later sample.

    The entry into the band is interpolated between the last sample outside it and the next.
    ``target`` may be a scalar or an array like ``y``. Returns 0 if the response never leaves the
    band after the step and NaN if it is outside the band at the last sample.
    """
    t = np.asarray(t, float)
    dev = np.abs(np.asarray(y, float) - np.asarray(target, float))
    start = int(np.searchsorted(t, t_step - 1e-12))
    d, tt = dev[start:], t[start:]
    if d.size == 0 or not np.isfinite(d[-1]) or d[-1] > band:
        return float("nan")
    outside = np.flatnonzero(~(d <= band))
    if outside.size == 0:
        return 0.0
    j = int(outside[-1])
    frac = (d[j] - band) / (d[j] - d[j + 1]) if d[j] != d[j + 1] else 1.0
    return float(tt[j] + frac * (tt[j + 1] - tt[j]) - t_step)


def overshoot_pct(y: np.ndarray, y0: float, y1: float) -> float:
    """Peak excursion beyond ``y1`` in the direction of the step, % of |y1 - y0| (>= 0)."""
    sign = 1.0 if y1 >= y0 else -1.0
    peak = np.nanmax(sign * (np.asarray(y, float) - y1))
    return float(max(0.0, peak) / abs(y1 - y0) * 100.0)


def smoothness(u: np.ndarray) -> float:
    """Var(delta u): variance of the step-to-step change of ``u`` (K, N), pooled over sections."""
    du = np.diff(np.asarray(u, float), axis=0)
    return float(np.nanvar(du))


def episode_metrics(tr: Trajectories, e: int, stepped_section: int | None = None,
                    windows: dict | None = None) -> dict[str, float]:
    """Every metric of episode ``e`` (see docs/evaluation.md).

    Parameters
    ----------
    tr : Trajectories
    e : int
    stepped_section : int, optional
        1-based section of a tension step (adds the step metrics).
    windows : dict
        ``settling_band_pct`` (% of the step, or of the final value with ``settling_band="final"``),
        ``rise_low_pct``, ``rise_high_pct``, ``adjacent_band`` [N], ``steady_state_fraction`` (the
        tail of the episode the steady-state error averages over).
    """
    w = dict(DEFAULT_WINDOWS)
    w.update(windows or {})
    if w["settling_band"] not in SETTLING_BANDS:
        raise ValueError(f"case.metrics.settling_band={w['settling_band']!r}: must be one of {', '.join(SETTLING_BANDS)}")
    K = int(tr.length[e])
    eT = tr.T[e, 1:K + 1] - tr.T_ref[e, :K]
    ev = tr.v[e, 1:K + 1] - tr.v_ref[e, :K]
    n = eT.shape[1]
    out = {
        "tension_mae": mae(eT), "tension_rmse": rmse(eT), "velocity_mae": mae(ev), "velocity_rmse": rmse(ev),
        "episode_reward": float(np.nansum(tr.reward[e, :K])),
        "control_smoothness": smoothness(tr.applied[e, :K]),
        "terminated": float(tr.terminated[e]), "steps": float(K),
    }
    for i in range(n):
        out[f"tension_mae_s{i + 1}"] = mae(eT[:, i])
        out[f"tension_rmse_s{i + 1}"] = rmse(eT[:, i])
        out[f"velocity_mae_s{i + 1}"] = mae(ev[:, i])
        out[f"velocity_rmse_s{i + 1}"] = rmse(ev[:, i])
    out.update(section_metrics(tr, e, w))
    if stepped_section is not None:
        out.update(step_metrics(tr, e, int(stepped_section) - 1, w))
    return out


def section_metrics(tr: Trajectories, e: int, w: dict) -> dict[str, float]:
    """Settling time, steady-state error and tension extremes of every section of episode ``e``.

    * ``steady_state_error_s<i>``: mean |T - T_ref| [N] over the last ``steady_state_fraction``
      of the steps the episode ran.
    * ``settling_time_s<i>`` [s]: from the first reference change of the episode (any section,
      t = 0 if none) until the section stays within its band of its final reference. The band
      is ``settling_band_pct`` % of the size of that section's own reference step (or, for a
      section that does not step, of the largest step of the episode) with
      ``settling_band="step"``, or of the section's final reference with ``"final"``. NaN when a
      "step" band has no step to size it, or the section ends outside its band.
    * ``min_tension_s<i>``, ``max_tension_s<i>`` [N]: extremes over the episode.
    """
    K = int(tr.length[e])
    T, ref = tr.T[e, 1:K + 1], tr.T_ref[e, :K]
    n = T.shape[1]
    tail = max(1, int(round(float(w["steady_state_fraction"]) * K)))
    change = np.abs(np.diff(tr.T_ref[e, :K], axis=0)) > 1e-9  # (K-1, N): changes between steps k and k+1
    steps_at = np.flatnonzero(change.any(axis=1))
    k_first = int(steps_at[0]) + 1 if steps_at.size else 0
    step_size = np.abs(ref[-1] - ref[k_first - 1]) if steps_at.size else np.zeros(n)
    t = np.arange(K + 1) * tr.dt
    target = np.vstack([tr.T_ref[e, :1], ref])  # reference of sample t_k: the one of the step that led to it
    out = {}
    for i in range(n):
        if w["settling_band"] == "final":
            band = w["settling_band_pct"] / 100 * abs(ref[-1, i])
        else:
            size = step_size[i] if step_size[i] > 1e-9 else float(step_size.max(initial=0.0))
            band = w["settling_band_pct"] / 100 * size if size > 1e-9 else float("nan")
        out[f"steady_state_error_s{i + 1}"] = mae(T[-tail:, i] - ref[-tail:, i])
        out[f"settling_time_s{i + 1}"] = (float("nan") if not np.isfinite(band) else
                                         settling_time(t, tr.T[e, :K + 1, i], target[:, i], band, k_first * tr.dt))
        out[f"min_tension_s{i + 1}"] = float(np.nanmin(tr.T[e, :K + 1, i]))
        out[f"max_tension_s{i + 1}"] = float(np.nanmax(tr.T[e, :K + 1, i]))
    return out


def step_metrics(tr: Trajectories, e: int, j: int, w: dict) -> dict[str, float]:
    """Step-response metrics of section index ``j`` (0-based) and its neighbours' disturbance."""
    K = int(tr.length[e])
    ref = tr.T_ref[e, :K, j]
    changes = np.flatnonzero(np.abs(np.diff(ref)) > 1e-9)
    if changes.size == 0:
        raise ValueError(f"case.stepped_section={j + 1}: its tension reference never steps")
    k_s = int(changes[0]) + 1  # first step with the new reference
    y0, y1 = float(ref[k_s - 1]), float(ref[k_s])
    t = np.arange(K + 1) * tr.dt
    t_step = k_s * tr.dt
    y = tr.T[e, :K + 1, j]
    eT = tr.T[e, 1:K + 1] - tr.T_ref[e, :K]
    out = {
        "step_mae": mae(eT[:, j]), "step_rmse": rmse(eT[:, j]),
        "rise_time": rise_time(t, y, y0, y1, t_step, w["rise_low_pct"] / 100, w["rise_high_pct"] / 100),
        "settling_time": settling_time(t, y, y1, w["settling_band_pct"] / 100 * (
            abs(y1 - y0) if w["settling_band"] == "step" else abs(y1)), t_step),
        "overshoot_pct": overshoot_pct(y[k_s:], y0, y1),
    }
    others = [i for i in range(eT.shape[1]) if i != j]
    if others:
        # reference of the sample at t_k is the one in force during the step that led to it
        target = np.vstack([tr.T_ref[e, :1], tr.T_ref[e, :K]])
        dev = [np.nanmax(np.abs(tr.T[e, k_s:K + 1, i] - target[k_s:, i])) for i in others]
        sett = [settling_time(t, tr.T[e, :K + 1, i], target[:, i], w["adjacent_band"], t_step) for i in others]
        out["adjacent_max_deviation"] = float(np.max(dev))
        out["adjacent_settling_time"] = float(np.max(sett))
    else:
        out["adjacent_max_deviation"] = float("nan")
        out["adjacent_settling_time"] = float("nan")
    return out


def summarise(per_episode: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean and (population) std over episodes of every metric, NaNs ignored (count in ``n``)."""
    keys = list(per_episode[0])
    out = {}
    for k in keys:
        vals = np.array([p[k] for p in per_episode], dtype=float)
        ok = vals[np.isfinite(vals)]
        out[k] = {"mean": float(ok.mean()) if ok.size else float("nan"),
                  "std": float(ok.std()) if ok.size else float("nan"), "n": int(ok.size)}
    return out
