"""The paper's MDP over a batch of lines: the one core behind every environment.

:class:`LineTask` owns no randomness of its own: every draw comes from the generator handed to
:meth:`LineTask.reset`, and the whole episode's reference and noise are drawn there, so the
noise sequence does not depend on the actions (every controller sees the same disturbances).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from r2r_toolkit.plant import Plant, PlantParams, feedforward_torque, steady_state_velocity
from r2r_toolkit.task import xp
from r2r_toolkit.task.action import apply_action
from r2r_toolkit.task.observation import centralised_observation, observation_size
from r2r_toolkit.task.references import Reference, ReferenceDistribution, ReferenceSchedule
from r2r_toolkit.task.reward import RewardTerms, line_reward, local_reward, reward_terms
from r2r_toolkit.task.spec import TaskSpec

TERMINATION_REASONS = ("", "non_finite_state", "tension_limit", "velocity_limit")


class ActionError(ValueError):
    """An action is NaN, infinite, of the wrong shape or outside [-1, 1]."""


@dataclass
class StepResult:
    """What one batched step returns (every array has leading dimension B).

    The batched torch task returns the same record with torch tensors in place of the arrays.
    """

    obs: np.ndarray  # (B, 7N+1) float32
    reward: np.ndarray  # (B,) line reward
    local_reward: np.ndarray  # (B, N)
    terminated: np.ndarray  # (B,) bool
    truncated: np.ndarray  # (B,) bool
    termination: np.ndarray  # (B,) int index into TERMINATION_REASONS
    torque: np.ndarray  # (B, N) applied torque [N m]
    terms: RewardTerms


class LineTask:
    """B independent lines running the paper's task, vectorised over the batch.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    reference : ReferenceSchedule or ReferenceDistribution
        Used at every reset; :meth:`set_reference` replaces it (a curriculum does this).
    n_envs : int
        Batch size B.
    """

    ACTION_TOLERANCE = 1e-6

    def __init__(self, plant: PlantParams, spec: TaskSpec, reference: Reference, n_envs: int = 1,
                 design_plant: Optional[PlantParams] = None, disturbance: Optional[np.ndarray] = None):
        self.params = plant
        #: the line the feed-forward torque is computed for (the design line; ``plant`` unless a case
        #: simulates a line that differs from it)
        self.design_params = plant if design_plant is None else design_plant
        if self.design_params.n_sections != plant.n_sections:
            raise ValueError(f"design_plant.n_sections={self.design_params.n_sections}: must equal the "
                             f"simulated line's {plant.n_sections}")
        self.plant = Plant(plant)
        self.spec = spec
        self.n = plant.n_sections
        self.n_envs = n_envs
        self.disturbance = None
        if disturbance is not None:
            d = np.asarray(disturbance, dtype=np.float64)
            if d.shape != (spec.max_steps, plant.n_sections) or not np.all(np.isfinite(d)):
                raise ValueError(f"disturbance: expected finite torques of shape {(spec.max_steps, plant.n_sections)}, "
                                 f"got shape {d.shape}")
            self.disturbance = d
        _check_stiffness(plant, spec)
        self.obs_size = observation_size(self.n)
        self.set_reference(reference)
        B, K, N = n_envs, spec.max_steps, self.n
        self.T = np.zeros((B, N))
        self.v = np.zeros((B, N))
        self.a_filt = np.zeros((B, N))
        self.a_prev_raw = np.zeros((B, N))
        self.k = np.zeros(B, dtype=np.int64)
        self.T_ref = np.zeros((B, K, N))
        self.v0 = np.zeros((B, K))
        self.v_ref = np.zeros((B, K, N))
        self.u_ff = np.zeros((B, K, N))
        self.noise = np.zeros((B, K, N))
        self._rows = np.arange(B)

    STATE_FIELDS = ("T", "v", "a_filt", "a_prev_raw", "k", "T_ref", "v0", "v_ref", "u_ff", "noise")

    def state(self) -> dict[str, np.ndarray]:
        """Copies of the batch's arrays (state, episode references and noise), for checkpoints."""
        return {k: getattr(self, k).copy() for k in self.STATE_FIELDS}

    def load_state(self, d: dict) -> None:
        """Inverse of :meth:`state` (the reference itself is set apart, with :meth:`set_reference`)."""
        for k in self.STATE_FIELDS:
            cur = getattr(self, k)
            arr = np.asarray(d[k])
            if arr.shape != cur.shape:
                raise ValueError(f"line state {k}: shape {arr.shape}, expected {cur.shape}")
            setattr(self, k, arr.astype(cur.dtype, copy=True))

    def set_line(self, plant: PlantParams) -> None:
        """Simulate ``plant`` from the next reset on (a line that differs from the design line,
        e.g. a domain-randomised one); the feed-forward torque keeps the design line's."""
        if plant.n_sections != self.n:
            raise ValueError(f"set_line: plant.n_sections={plant.n_sections}: must equal the design line's {self.n}")
        _check_stiffness(plant, self.spec)
        if plant.dt != self.params.dt:
            raise ValueError(f"set_line: plant.dt={plant.dt}: must equal the line's {self.params.dt} s")
        self.params = plant
        self.plant = Plant(plant)

    # ------------------------------------------------------------------ references
    def set_reference(self, reference: Reference) -> None:
        """Validate ``reference`` and use it from the next reset on."""
        bounds = self.spec.reward.tension_bounds
        if isinstance(reference, ReferenceSchedule):
            reference.validate(self.n, bounds)
            self._schedule = reference.build(self.n, self.spec.max_steps, self.params.dt)
        elif isinstance(reference, ReferenceDistribution):
            reference.validate(bounds)
            self._schedule = None
        else:
            raise TypeError(f"reference: expected a ReferenceSchedule or ReferenceDistribution, got {reference!r}")
        self.reference = reference

    # ------------------------------------------------------------------ reset / step
    def reset(self, rng: np.random.Generator, mask: Optional[np.ndarray] = None) -> np.ndarray:
        """Start new episodes for the envs in ``mask`` (all when ``None``); return all obs."""
        idx = self._rows if mask is None else np.flatnonzero(mask)
        m = len(idx)
        if m:
            K, N, s = self.spec.max_steps, self.n, self.spec
            if self._schedule is not None:
                T_ref = np.broadcast_to(self._schedule[0], (m, K, N))
                v0 = np.broadcast_to(self._schedule[1], (m, K))
            else:
                T_ref, v0 = self.reference.sample(rng, m, N, K)
            v_ref = steady_state_velocity(self.params, T_ref, v0)
            self.T_ref[idx], self.v0[idx], self.v_ref[idx] = T_ref, v0, v_ref
            if self.design_params is self.params:
                self.u_ff[idx] = feedforward_torque(self.params, T_ref, v_ref)
            else:  # the feed-forward of the line as designed, not of the one simulated
                d = self.design_params
                self.u_ff[idx] = feedforward_torque(d, T_ref, steady_state_velocity(d, T_ref, v0))
            self.noise[idx] = s.noise_std * rng.standard_normal((m, K, N)) if s.noise_std > 0 else 0.0
            T0, vv0 = T_ref[:, 0].copy(), v_ref[:, 0].copy()
            if s.init_tension_std > 0:
                T0 += s.init_tension_std * rng.standard_normal((m, N))
            if s.init_velocity_std > 0:
                vv0 += s.init_velocity_std * rng.standard_normal((m, N))
            self.T[idx], self.v[idx] = T0, vv0
            if s.action_mode == "residual":
                self.a_filt[idx] = 0.0
            else:  # the best an absolute actuator can do to hold the start
                self.a_filt[idx] = np.clip(self.u_ff[idx, 0] / s.u_scale, -1.0, 1.0)
            self.a_prev_raw[idx] = self.a_filt[idx]
            self.k[idx] = 0
        return self.observation()

    def observation(self) -> np.ndarray:
        """Current centralised observations, shape (B, 7N + 1)."""
        kk = np.minimum(self.k, self.spec.max_steps - 1)
        r = self._rows
        return centralised_observation(
            self.spec, self.T, self.v, self.T_ref[r, kk], self.v_ref[r, kk], self.a_filt,
            self.k / self.spec.max_steps,
        )

    def check_action(self, action) -> np.ndarray:
        """Return ``action`` as a (B, N) float array or raise :class:`ActionError`."""
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":
            raise ActionError(f"action dtype {raw.dtype}: must be numbers (int or float)")
        a = raw.astype(np.float64)
        if a.shape != (self.n_envs, self.n):
            raise ActionError(f"action shape {a.shape}: expected {(self.n_envs, self.n)}")
        if not np.all(np.isfinite(a)):
            raise ActionError(f"action {a.tolist()}: contains NaN or inf")
        if np.any(np.abs(a) > 1.0 + self.ACTION_TOLERANCE):
            raise ActionError(f"action {a.tolist()}: outside the action space [-1, 1]")
        return np.clip(a, -1.0, 1.0)

    def step(self, action) -> StepResult:
        """Apply normalised actions (B, N) in [-1, 1] for one control period."""
        a = self.check_action(action)
        s, r = self.spec, self._rows
        k = np.minimum(self.k, s.max_steps - 1)
        a_filt, torque, u, u_prev = apply_action(s, a, self.a_filt, self.a_prev_raw, self.noise[r, k], self.u_ff[r, k])
        if self.disturbance is not None:  # unmeasured load torque on the rollers [N m]
            torque = torque + self.disturbance[k]
        T, v = self.plant.step(self.T, self.v, self.v0[r, k], torque)
        terms = reward_terms(s.reward, T, v, self.T_ref[r, k], self.v_ref[r, k], u, u_prev)
        reward = line_reward(s.reward, terms)
        local = local_reward(s.reward, terms)
        termination = self._termination(T, v)
        bad = termination > 0
        reward = np.where(np.isfinite(reward), reward, -s.reward.scale * s.reward.w_viol * 1e3)
        local = np.where(np.isfinite(local), local, -s.reward.scale * s.reward.w_viol * 1e3)
        self.T, self.v, self.a_filt, self.a_prev_raw = T, v, a_filt, a
        self.k = self.k + 1
        truncated = (self.k >= s.max_steps) & ~bad
        return StepResult(self.observation(), reward, local, bad, truncated, termination, torque, terms)

    def _termination(self, T, v) -> np.ndarray:
        return termination(self.spec, T, v)


def _check_stiffness(plant: PlantParams, spec: TaskSpec) -> None:
    """A steady state needs T < EA: the web's stiffness must exceed the upper hard tension limit."""
    if plant.EA <= spec.tension_hard_limits[1]:
        raise ValueError(f"EA={plant.EA:g} N: must exceed tension_hard_limits upper "
                         f"{spec.tension_hard_limits[1]:g} N (steady state needs T < EA)")


def termination(spec: TaskSpec, T: Any, v: Any) -> Any:
    """Per-row termination code (see :data:`TERMINATION_REASONS`) of states (B, N), arrays or tensors."""
    (tlo, thi), (vlo, vhi) = spec.tension_hard_limits, spec.velocity_hard_limits
    return xp.termination_codes(((T < tlo) | (T > thi)).any(-1), ((v < vlo) | (v > vhi)).any(-1),
                                xp.all_finite(T, v))
