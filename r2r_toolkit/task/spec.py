"""The paper's task as data: action mapping, observation scaling, reward weights, limits."""

from __future__ import annotations

from dataclasses import dataclass, field

from r2r_toolkit.errors import ConfigError

ACTION_MODES = ("residual", "absolute")
NOISE_MODES = ("torque", "action")
EFFORT_SIGNALS = ("smoothed", "raw")
VIOLATION_MODES = ("hinge", "count")


class TaskConfigError(ConfigError):
    """A task option is out of its allowed range (message names field and value)."""


def _check_pair(name: str, value: object) -> None:
    """Raise :class:`TaskConfigError` unless ``value`` is two finite numbers ``[low, high]``."""
    import math

    ok = isinstance(value, (tuple, list)) and len(value) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
    if not ok:
        shown = list(value) if isinstance(value, (tuple, list)) else value
        raise TaskConfigError(f"{name}={shown!r}: must be two finite numbers [low, high]")


@dataclass(frozen=True)
class RewardSpec:
    """Weights and thresholds of the paper's reward (Eq. 4), all SI units.

    r = scale * [ -w_T MSE(T, T_ref) - w_v MSE(v, v_ref) - w_c ||u||^2 - w_s ||u_t - u_{t-1}||^2
                  - w_viol V(T) + w_succ 1{success} ]

    The paper leaves open what u and V(T) are. Here u is the normalised action that reaches the
    plant after the EMA filter (``effort_signal="smoothed"``; ``"raw"`` uses the policy output),
    i.e. the *residual* around the feed-forward torque in residual mode; V(T) is the summed
    distance [N] of each tension outside ``tension_bounds`` (``violation="hinge"``) or the number
    of sections outside (``"count"``).
    """

    w_T: float = 100.0
    w_v: float = 1000.0
    w_c: float = 0.1
    w_s: float = 0.5
    w_viol: float = 100.0
    w_succ: float = 1.0
    scale: float = 0.01
    tension_bounds: tuple[float, float] = (10.0, 50.0)
    success_tension: float = 0.5
    success_velocity: float = 0.001
    effort_signal: str = "smoothed"
    violation: str = "hinge"


@dataclass(frozen=True)
class TaskSpec:
    """Everything of the MDP except the plant and the reference.

    Parameters
    ----------
    max_steps : int
        Episode length in control steps (500 = 5 s at dt 0.01 s); reaching it is truncation.
    action_mode : {"residual", "absolute"}
        ``residual`` (default): torque = u_ff(reference) + u_scale * (a~ + w). ``absolute``: the
        paper's literal torque = u_scale * (a~ + w); with u_scale = 2 N m it cannot hold the
        nominal point (friction alone needs f_b v / R = 2.53 N m, the last roller ~3.73 N m).
    u_scale : float
        Torque per unit of normalised action [N m].
    ema_beta : float
        EMA coefficient beta of Eq. 3, in (0, 1]: a~_t = beta a_t + (1 - beta) a~_{t-1}.
    noise_std : float
        Standard deviation of the Gaussian noise on the normalised action.
    noise_on : {"torque", "action"}
        ``torque``: noise added after the EMA filter (a torque disturbance of std
        noise_std * u_scale N m, the paper's "+-5 % stochastic torque variation"); ``action``:
        added to the policy output before the filter.
    T_nominal, T_range, v_nominal, v_range : float
        Observation normalisation [N], [N], [m/s], [m/s]: x_norm = (x - nominal) / range.
    error_gain : float
        Extra gain on the normalised tracking errors of the observation (1 = the paper's).
    tension_hard_limits, velocity_hard_limits : (float, float)
        Physical limits [N], [m/s]; leaving them terminates the episode (``info["termination"]``).
    obs_clip : float
        Observations are clipped to [-obs_clip, obs_clip] (never NaN or inf).
    init_tension_std, init_velocity_std : float
        Std of a Gaussian perturbation of the initial equilibrium [N], [m/s] (0 = start exactly at
        the equilibrium of the initial reference, the paper's test cases).
    reward : RewardSpec
    """

    max_steps: int = 500
    action_mode: str = "residual"
    u_scale: float = 2.0
    ema_beta: float = 0.7
    noise_std: float = 0.05
    noise_on: str = "torque"
    T_nominal: float = 30.0
    T_range: float = 40.0
    v_nominal: float = 0.01
    v_range: float = 0.02
    error_gain: float = 1.0
    tension_hard_limits: tuple[float, float] = (0.0, 200.0)
    velocity_hard_limits: tuple[float, float] = (-0.1, 0.5)
    obs_clip: float = 50.0
    init_tension_std: float = 0.0
    init_velocity_std: float = 0.0
    reward: RewardSpec = field(default_factory=RewardSpec)

    def __post_init__(self) -> None:
        checks = [
            ("max_steps", self.max_steps >= 1, "must be >= 1"),
            ("u_scale", self.u_scale > 0, "must be > 0"),
            ("ema_beta", 0 < self.ema_beta <= 1, "must be in (0, 1]"),
            ("noise_std", self.noise_std >= 0, "must be >= 0"),
            ("T_range", self.T_range > 0, "must be > 0"),
            ("v_range", self.v_range > 0, "must be > 0"),
            ("obs_clip", self.obs_clip > 0, "must be > 0"),
            ("init_tension_std", self.init_tension_std >= 0, "must be >= 0"),
            ("init_velocity_std", self.init_velocity_std >= 0, "must be >= 0"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                raise TaskConfigError(f"{name}={getattr(self, name)!r}: {allowed}")
        for name, value, allowed in [
            ("action_mode", self.action_mode, ACTION_MODES),
            ("noise_on", self.noise_on, NOISE_MODES),
            ("reward.effort_signal", self.reward.effort_signal, EFFORT_SIGNALS),
            ("reward.violation", self.reward.violation, VIOLATION_MODES),
        ]:
            if value not in allowed:
                raise TaskConfigError(f"{name}={value!r}: must be one of {', '.join(allowed)}")
        for name, value in (("reward.tension_bounds", self.reward.tension_bounds),
                            ("tension_hard_limits", self.tension_hard_limits),
                            ("velocity_hard_limits", self.velocity_hard_limits)):
            _check_pair(name, value)
        lo, hi = self.reward.tension_bounds
        if not lo < hi:
            raise TaskConfigError(f"reward.tension_bounds=[{lo}, {hi}]: need lower < upper")
        if self.tension_hard_limits[0] >= self.tension_hard_limits[1]:
            raise TaskConfigError(f"tension_hard_limits={self.tension_hard_limits}: need lower < upper")
        if self.velocity_hard_limits[0] >= self.velocity_hard_limits[1]:
            raise TaskConfigError(f"velocity_hard_limits={self.velocity_hard_limits}: need lower < upper")
