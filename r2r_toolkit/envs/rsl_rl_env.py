"""rsl-rl ``VecEnv`` adapter over :class:`~r2r_toolkit.envs.torch_line.TorchLineTask`.

Two views of the same batch of lines:

``view="centralised"`` (the paper's MDP)
    one agent per line: ``num_envs`` = B, ``num_actions`` = N, observation group ``policy`` =
    the 7N+1 centralised observation, reward = the paper's line reward.
``view="per_roller"`` (the PettingZoo view at batch speed)
    one parameter-shared agent per roller, rollers stacked in the batch dimension (agent
    ``b * N + i`` is roller i of line b): ``num_envs`` = B N, ``num_actions`` = 1, group
    ``policy`` = the 12-feature local observation of
    :func:`r2r_toolkit.task.local_observation`, group ``critic`` = local + centralised
    observation (a centralised critic), reward = (1 - local_ratio) r_line + local_ratio r_i,
    as :class:`~r2r_toolkit.envs.parallel.R2RParallelEnv`.

Episodes that end are reset in place (per env) inside :meth:`R2RVecEnv.step`, which then
returns the first observation of the new episode, as rsl-rl expects. ``dones`` is
``terminated | truncated``; ``extras["time_outs"]`` flags the time-limit truncations (rsl-rl
bootstraps on them); ``extras["log"]`` carries means of finished episodes (``/episode/...``)
and the curriculum phase.

A curriculum is a list of ``(end, reference)`` pairs: phase j holds while the training progress
p = env steps taken / ``total_steps`` is below its ``end`` (the paper's rule, Sec. 2.5).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from r2r_toolkit.envs.factory import build_line_task
from r2r_toolkit.envs.torch_line import TorchLineTask
from r2r_toolkit.task import LOCAL_OBS_SIZE, Reference, local_observation

VIEWS = ("centralised", "per_roller")


class R2RVecEnv(VecEnv):
    """B web lines as one rsl-rl vectorised environment.

    Parameters
    ----------
    num_envs : int
        Number of lines B (agents: B, or B N in the per-roller view).
    view : {"centralised", "per_roller"}
    local_ratio : float
        Per-roller view only: weight of each roller's local reward in [0, 1].
    device : str
        Torch device of the state and of every returned tensor.
    dtype : torch.dtype
        Floating type of the plant state (observations are float32).
    seed : int
        Seed of the numpy generator every episode is drawn from.
    curriculum : sequence of (float, Reference), optional
        Phases ``(end, reference)``; needs ``total_steps``.
    total_steps : int, optional
        Env steps (calls to :meth:`step`) of the whole run, the denominator of the progress.
    **kwargs
        Plant, task and reference options as for every env
        (see :func:`r2r_toolkit.envs.factory.build_line_task`).
    """

    def __init__(self, num_envs: int = 1, view: str = "centralised", local_ratio: float = 0.0,
                 device: str = "cpu", dtype: torch.dtype = torch.float32, seed: int = 0,
                 curriculum: Optional[Sequence[tuple[float, Reference]]] = None,
                 total_steps: Optional[int] = None, **kwargs: Any) -> None:
        if view not in VIEWS:
            raise ValueError(f"view={view!r}: must be one of {', '.join(VIEWS)}")
        if not 0.0 <= local_ratio <= 1.0:
            raise ValueError(f"local_ratio={local_ratio!r}: must be in [0, 1]")
        proto = build_line_task(n_envs=1, **kwargs)  # parses and validates every option
        self.task = TorchLineTask(proto.params, proto.spec, proto.reference, num_envs, device, dtype)
        self.view, self.local_ratio = view, float(local_ratio)
        self.n = self.task.n
        self.lines = int(num_envs)
        self.agents_per_line = self.n if view == "per_roller" else 1
        self.num_envs = self.lines * self.agents_per_line
        self.num_actions = 1 if view == "per_roller" else self.n
        self.max_episode_length = self.task.spec.max_steps
        self.device = self.task.device
        self.rng = np.random.default_rng(seed)
        self.phases = list(curriculum or [])
        if self.phases and not total_steps:
            raise ValueError("total_steps: a curriculum needs the run's total env steps (> 0)")
        self.total_steps = int(total_steps or 0)
        self.common_step_counter = 0
        self.phase = 0
        if self.phases:
            self.task.set_reference(self.phases[0][1])
        self.cfg = {
            "view": view, "num_envs": self.lines, "local_ratio": self.local_ratio,
            "n_sections": self.n, "plant": repr(self.task.params), "task": repr(self.task.spec),
        }
        self._ep_return = torch.zeros(self.lines, dtype=torch.float64, device=self.device)
        self._ep_success = torch.zeros(self.lines, dtype=torch.float64, device=self.device)
        # steps this env took in its current episode: differs from task.k for the first episodes
        # after the runner's init_at_random_ep_len moved k forward
        self._ep_steps = torch.zeros(self.lines, dtype=torch.float64, device=self.device)
        self._obs = self.task.reset(self.rng)

    # ------------------------------------------------------------------ VecEnv contract
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps taken in the current episode, shape (num_envs,) (int64)."""
        return self.task.k.repeat_interleave(self.agents_per_line)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # the runner's init_at_random_ep_len writes here; one value per line is kept
        value = torch.as_tensor(value, device=self.device).reshape(self.lines, self.agents_per_line)
        self.task.k = value[:, 0].to(torch.long).clamp(0, self.max_episode_length - 1)

    def get_observations(self) -> TensorDict:
        """Current observation groups (``policy`` and ``critic``), batch size (num_envs,)."""
        return self._groups(self._obs)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step every line with ``actions`` (num_envs, num_actions) and reset finished ones.

        Returns
        -------
        obs : TensorDict
            Observations after the step; for envs that finished, of the new episode.
        rewards : Tensor (num_envs,)
        dones : Tensor (num_envs,) int64
            1 where the episode ended (terminated or time limit).
        extras : dict
            ``time_outs`` (num_envs,) bool and ``log`` (dict of scalars).
        """
        self._advance_curriculum()
        a = actions.reshape(self.lines, self.n)
        res = self.task.step(a)
        done = res.terminated | res.truncated
        self._ep_return += res.reward.to(torch.float64)
        self._ep_success += res.terms.success.all(-1).to(torch.float64)
        self._ep_steps += 1.0
        log: dict[str, Any] = {"/curriculum/phase": float(self.phase)}
        if bool(done.any()):
            lengths = self._ep_steps[done]
            log["/episode/line_reward"] = self._ep_return[done].mean()
            log["/episode/length"] = lengths.mean()
            log["/episode/success_fraction"] = (self._ep_success[done] / lengths).mean()
            log["/episode/terminated"] = res.terminated[done].to(torch.float64).mean()
            self._ep_return[done] = 0.0
            self._ep_success[done] = 0.0
            self._ep_steps[done] = 0.0
            self._obs = self.task.reset(self.rng, done)
        else:
            self._obs = res.obs
        self.common_step_counter += 1
        if self.view == "per_roller":
            lr = self.local_ratio
            rew = (1.0 - lr) * res.reward[:, None] + lr * res.local_reward
            rewards = rew.reshape(-1)
        else:
            rewards = res.reward
        k = self.agents_per_line
        extras = {"time_outs": res.truncated.repeat_interleave(k), "log": log}
        dones = done.repeat_interleave(k).to(torch.long)
        return self._groups(self._obs), rewards.to(torch.float32), dones, extras

    # ------------------------------------------------------------------ helpers
    def _groups(self, obs: torch.Tensor) -> TensorDict:
        if self.view == "centralised":
            return TensorDict({"policy": obs, "critic": obs}, batch_size=[self.num_envs], device=self.device)
        local = local_observation(obs, self.n).reshape(self.num_envs, LOCAL_OBS_SIZE)
        glob = obs.repeat_interleave(self.n, dim=0)
        return TensorDict({"policy": local, "critic": torch.cat([local, glob], dim=-1)},
                          batch_size=[self.num_envs], device=self.device)

    def _advance_curriculum(self) -> None:
        if not self.phases:
            return
        p = self.common_step_counter / self.total_steps
        j = self.phase
        while j < len(self.phases) - 1 and p >= self.phases[j][0]:
            j += 1
        if j != self.phase:
            self.phase = j
            self.task.set_reference(self.phases[j][1])

    def set_reference(self, reference: Reference) -> None:
        """Use ``reference`` for every episode started from now on."""
        self.task.set_reference(reference)

    def close(self) -> None:
        """Nothing to release (kept for API symmetry)."""
