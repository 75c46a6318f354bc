"""The paper's task over thousands of lines at once, in torch, on any device.

:class:`TorchLineTask` is the torch twin of :class:`r2r_toolkit.task.LineTask`: the same
plant core (:func:`r2r_toolkit.plant.dynamics.step`, called with tensors), the same MDP
(residual/absolute action, EMA, per-episode noise, the paper's reward, hard-limit termination,
time-limit truncation) on a batch of shape ``(num_envs, N)``.

Episodes are drawn exactly as the numpy core draws them: :meth:`TorchLineTask.reset` runs
:meth:`LineTask.reset` on a scratch numpy task for the envs being reset (same generator, same
draw order) and moves the episode (references, feed-forward torques, noise, start state) to the
device. So for the same generator both cores see the same references and noise. The per-step
functions (observation, reward terms, termination) are the numpy core's own, written over
:mod:`r2r_toolkit.task.xp` for arrays and tensors alike; ``tests/test_torch_env.py`` checks the
two cores step for step.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import torch

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.plant.dynamics import coefficients
from r2r_toolkit.plant.dynamics import step as plant_step
from r2r_toolkit.task import (
    LineTask,
    Reference,
    StepResult,
    TaskSpec,
    centralised_observation,
    line_reward,
    local_reward,
    observation_size,
    reward_terms,
)
from r2r_toolkit.task.action import apply_action
from r2r_toolkit.task.line_task import termination


class TorchLineTask:
    """B independent lines running the paper's task as torch tensors on one device.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    reference : ReferenceSchedule or ReferenceDistribution
        Used at every reset; :meth:`set_reference` replaces it (a curriculum does this).
    num_envs : int
        Batch size B.
    device : str or torch.device
        Where the state lives (``"cpu"``, ``"cuda"``...).
    dtype : torch.dtype
        Floating type of the state and the episode data (float32 for speed, float64 for
        bit-level comparisons with the numpy core). Observations are float32 either way.

    Notes
    -----
    Memory: the whole episode (references, feed-forward torque, noise) is stored per env,
    about 4 K N B values (K = max_steps): ~400 MB at B = 16384, N = 3, float32.
    """

    def __init__(self, plant: PlantParams, spec: TaskSpec, reference: Reference, num_envs: int = 1,
                 device: Any = "cpu", dtype: torch.dtype = torch.float32) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs={num_envs}: must be >= 1")
        self.params, self.spec = plant, spec
        self.n = plant.n_sections
        self.num_envs = int(num_envs)
        self.device = torch.device(device)
        self.dtype = dtype
        self.obs_size = observation_size(self.n)
        # validation of the reference is the numpy core's (one place for the rules)
        self._scratch: Optional[LineTask] = None
        self.set_reference(reference)
        B, K, N = self.num_envs, spec.max_steps, self.n
        z = lambda *shape: torch.zeros(shape, dtype=dtype, device=self.device)  # noqa: E731
        self.T, self.v, self.a_filt, self.a_prev_raw = z(B, N), z(B, N), z(B, N), z(B, N)
        self.k = torch.zeros(B, dtype=torch.long, device=self.device)
        self.T_ref, self.v_ref, self.u_ff, self.noise = z(B, K, N), z(B, K, N), z(B, K, N), z(B, K, N)
        self.v0 = z(B, K)
        self._rows = torch.arange(B, device=self.device)
        self._c = coefficients(plant, like=self.T)

    # ------------------------------------------------------------------ references
    def set_reference(self, reference: Reference) -> None:
        """Validate ``reference`` (as :class:`LineTask` does) and use it from the next reset on."""
        self._scratch = LineTask(self.params, self.spec, reference, n_envs=1)
        self.reference = reference

    # ------------------------------------------------------------------ reset / step
    def reset(self, rng: np.random.Generator, mask: Optional[Any] = None) -> torch.Tensor:
        """Start new episodes for the envs in ``mask`` (all when ``None``); return all obs.

        Parameters
        ----------
        rng : numpy.random.Generator
            Every draw of the new episodes comes from it, in the numpy core's order.
        mask : bool array or tensor (B,), optional
        """
        if mask is None:
            idx = np.arange(self.num_envs)
        else:
            m = mask.detach().cpu().numpy() if isinstance(mask, torch.Tensor) else np.asarray(mask)
            idx = np.flatnonzero(m)
        if len(idx):
            line = self._scratch
            if line.n_envs != len(idx):
                line = LineTask(self.params, self.spec, self.reference, n_envs=len(idx))
                self._scratch = line
            line.reset(rng)
            ti = torch.as_tensor(idx, device=self.device)
            put = lambda a: torch.as_tensor(a, dtype=self.dtype).to(self.device)  # noqa: E731
            self.T_ref[ti], self.v_ref[ti], self.u_ff[ti] = put(line.T_ref), put(line.v_ref), put(line.u_ff)
            self.noise[ti], self.v0[ti] = put(line.noise), put(line.v0)
            self.T[ti], self.v[ti] = put(line.T), put(line.v)
            self.a_filt[ti], self.a_prev_raw[ti] = put(line.a_filt), put(line.a_prev_raw)
            self.k[ti] = 0
        return self.observation()

    def _at_k(self):
        k = self.k.clamp(max=self.spec.max_steps - 1)
        return self._rows, k

    def observation(self) -> torch.Tensor:
        """Current centralised observations, shape (B, 7N + 1), float32."""
        r, k = self._at_k()
        return centralised_observation(
            self.spec, self.T, self.v, self.T_ref[r, k], self.v_ref[r, k], self.a_filt,
            self.k.to(self.dtype) / self.spec.max_steps,
        )

    def step(self, action: torch.Tensor) -> StepResult:
        """Apply normalised actions (B, N) for one control period (clipped to [-1, 1]).

        Unlike the numpy core this does not raise on out-of-range actions: a Gaussian PPO
        policy samples outside the box and the env clips, as Isaac Lab tasks do. NaN actions
        raise ``ValueError``.
        """
        if action.shape != (self.num_envs, self.n):
            raise ValueError(f"action shape {tuple(action.shape)}: expected {(self.num_envs, self.n)}")
        a = action.to(device=self.device, dtype=self.dtype)
        if torch.isnan(a).any():
            raise ValueError("action: contains NaN")
        a = a.clamp(-1.0, 1.0)
        s = self.spec
        r, k = self._at_k()
        a_filt, torque, u, u_prev = apply_action(s, a, self.a_filt, self.a_prev_raw, self.noise[r, k], self.u_ff[r, k])
        p = self.params
        T, v = plant_step(self.T, self.v, self.v0[r, k], torque, self._c, p.dt, p.integrator, p.substeps)
        terms = reward_terms(s.reward, T, v, self.T_ref[r, k], self.v_ref[r, k], u, u_prev)
        penalty = -s.reward.scale * s.reward.w_viol * 1e3
        reward = line_reward(s.reward, terms)
        local = local_reward(s.reward, terms)
        reward = torch.where(torch.isfinite(reward), reward, torch.full_like(reward, penalty))
        local = torch.where(torch.isfinite(local), local, torch.full_like(local, penalty))
        termination = self._termination(T, v)
        bad = termination > 0
        self.T, self.v, self.a_filt, self.a_prev_raw = T, v, a_filt, a
        self.k = self.k + 1
        truncated = (self.k >= s.max_steps) & ~bad
        return StepResult(self.observation(), reward, local, bad, truncated, termination, torque, terms)

    def _termination(self, T: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        return termination(self.spec, T, v)
