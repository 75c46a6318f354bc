"""Lines seen as rollers: per-agent local observations, the line's state and per-agent rewards.

Two backends give the same interface (:class:`AgentStep`):

``batched`` (:class:`BatchedRollers`)
    B lines as one :class:`~r2r_toolkit.envs.torch_line.TorchLineTask`; local observations by
    :func:`~r2r_toolkit.task.local_observation`, all lines in one tensor.
``pettingzoo`` (:class:`PettingZooRollers`)
    B :class:`~r2r_toolkit.envs.parallel.R2RParallelEnv` instances driven through PettingZoo's
    parallel API (``reset``, ``step`` with ``{agent: action}`` dicts, ``state()``), as any
    PettingZoo learner would.

For one line and the same generator both backends draw the same episodes and return the same
numbers (``tests/test_marl.py``). An episode that ends is reset in place; the step reports the
observation it ended on (``final_local``, ``final_state``) so a time-out can be bootstrapped.
A curriculum is a list of ``(end, reference)`` phases switched on the run's progress.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np
import torch

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec, local_observation

BACKENDS = ("batched", "pettingzoo")


@dataclass
class AgentStep:
    """One step of B lines of N rollers (tensors, float32 unless stated).

    ``local`` (B, N, 12) and ``state`` (B, 7N+1): the observations to act on next (of the new
    episode where one ended); ``final_local``/``final_state``: the observation each step ended
    on; ``reward`` (B, N): each roller's mixed reward; ``line_reward`` (B,): the paper's;
    ``terminated``/``truncated`` (B,) bool.
    """

    local: torch.Tensor
    state: torch.Tensor
    final_local: torch.Tensor
    final_state: torch.Tensor
    reward: torch.Tensor
    line_reward: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor


class BatchedRollers:
    """B lines of N rollers on the batched torch line.

    Parameters
    ----------
    plant, spec : PlantParams, TaskSpec
    reference : Reference
        The first phase's reference distribution (or the only one).
    num_lines : int
    local_ratio : float
        Weight of the rollers' own reward shares (0: every roller gets the line reward).
    rng : numpy.random.Generator
        Every episode is drawn from it.
    dtype : torch.dtype
        The plant state's type (float64 for bit-level comparisons with the numpy core).
    """

    backend = "batched"

    def __init__(self, plant: PlantParams, spec: TaskSpec, reference: Any, num_lines: int, local_ratio: float,
                 rng: np.random.Generator, dtype: torch.dtype = torch.float32) -> None:
        from r2r_toolkit.envs.torch_line import TorchLineTask

        self.task = TorchLineTask(plant, spec, reference, num_envs=num_lines, dtype=dtype)
        self.n, self.num_lines, self.local_ratio, self.rng = plant.n_sections, int(num_lines), float(local_ratio), rng
        self._obs = self.task.reset(rng)

    def observe(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(local (B, N, 12), state (B, 7N+1)) of the current step."""
        return local_observation(self._obs, self.n), self._obs

    def set_reference(self, reference: Any) -> None:
        self.task.set_reference(reference)

    def step(self, action: torch.Tensor) -> AgentStep:
        """Step every line with ``action`` (B, N) in [-1, 1]; reset the lines that ended."""
        res = self.task.step(action)
        final = res.obs
        done = res.terminated | res.truncated
        lr = self.local_ratio
        reward = (1.0 - lr) * res.reward[:, None] + lr * res.local_reward
        self._obs = self.task.reset(self.rng, done) if bool(done.any()) else final
        local, state = self.observe()
        return AgentStep(local, state, local_observation(final, self.n), final, reward.float(),
                         res.reward.float(), res.terminated, res.truncated)

    STATE_KEYS = ("T", "v", "a_filt", "a_prev_raw", "k", "T_ref", "v_ref", "u_ff", "noise", "v0")

    def state_dict(self) -> dict:
        return {k: getattr(self.task, k).clone() for k in self.STATE_KEYS} | {"obs": self._obs.clone()}

    def load_state_dict(self, d: dict) -> None:
        for k in self.STATE_KEYS:
            setattr(self.task, k, d[k].clone())
        self._obs = d["obs"].clone()


class PettingZooRollers:
    """B lines of N rollers, each line a PettingZoo :class:`~r2r_toolkit.envs.parallel.R2RParallelEnv`.

    Actions go in as ``{agent: array([a])}`` dicts and observations, rewards and flags come back
    as dicts, through the parallel API; the episodes are drawn from one shared generator (line b
    resets after line b-1), so one line here equals one line of :class:`BatchedRollers`.
    """

    backend = "pettingzoo"

    def __init__(self, plant: PlantParams, spec: TaskSpec, reference: Any, num_lines: int, local_ratio: float,
                 rng: np.random.Generator) -> None:
        from r2r_toolkit.envs.parallel import R2RParallelEnv

        self.envs = [R2RParallelEnv(local_ratio=local_ratio, plant=plant, task=spec, reference=reference)
                     for _ in range(int(num_lines))]
        self.n, self.num_lines, self.rng = plant.n_sections, int(num_lines), rng
        self.agents = self.envs[0].possible_agents
        self._local = np.zeros((self.num_lines, self.n, 12), np.float32)
        for b, env in enumerate(self.envs):
            obs, _ = env.reset_with_generator(rng)
            self._local[b] = np.stack([obs[a] for a in self.agents])

    def observe(self) -> tuple[torch.Tensor, torch.Tensor]:
        state = np.stack([env.state() for env in self.envs])
        return torch.from_numpy(self._local.copy()), torch.from_numpy(state)

    def set_reference(self, reference: Any) -> None:
        for env in self.envs:
            env.line.set_reference(reference)

    def step(self, action: torch.Tensor) -> AgentStep:
        a = action.detach().cpu().numpy().astype(np.float64).clip(-1.0, 1.0)
        B, N = self.num_lines, self.n
        reward, line_r = np.zeros((B, N), np.float32), np.zeros(B, np.float32)
        term, trunc = np.zeros(B, bool), np.zeros(B, bool)
        final_local, final_state = np.zeros_like(self._local), np.zeros((B, 7 * N + 1), np.float32)
        for b, env in enumerate(self.envs):
            obs, rew, te, tr, info = env.step({ag: a[b, i:i + 1] for i, ag in enumerate(self.agents)})
            final_local[b] = np.stack([obs[ag] for ag in self.agents])
            final_state[b] = env.state()
            reward[b] = [rew[ag] for ag in self.agents]
            line_r[b] = info[self.agents[0]]["line_reward"]
            term[b], trunc[b] = te[self.agents[0]], tr[self.agents[0]]
            if term[b] or trunc[b]:
                obs, _ = env.reset_with_generator(self.rng)
            self._local[b] = np.stack([obs[ag] for ag in self.agents])
        local, state = self.observe()
        t = torch.from_numpy
        return AgentStep(local, state, t(final_local), t(final_state), t(reward), t(line_r), t(term), t(trunc))

    def state_dict(self) -> dict:
        return {"lines": [env.line.state() for env in self.envs], "local": self._local.copy()}

    def load_state_dict(self, d: dict) -> None:
        for env, s in zip(self.envs, d["lines"], strict=True):
            env.line.load_state(s)
            env.agents = env.possible_agents[:]
            env._obs = env.line.observation()
        self._local = np.asarray(d["local"], np.float32).copy()


def make_rollers(backend: str, plant: PlantParams, spec: TaskSpec, reference: Any, num_lines: int,
                 local_ratio: float, rng: np.random.Generator):
    """The backend's lines (``batched`` or ``pettingzoo``)."""
    cls = {"batched": BatchedRollers, "pettingzoo": PettingZooRollers}[backend]
    return cls(plant, spec, reference, num_lines, local_ratio, rng)


class Phases:
    """A curriculum's ``(end, reference)`` phases over a run's progress (line steps / total)."""

    def __init__(self, phases: Sequence[tuple[float, Any]], total: int) -> None:
        self.phases, self.total, self.current = list(phases), int(total), 0

    def reference(self, j: Optional[int] = None) -> Any:
        return self.phases[self.current if j is None else j][1]

    def advance(self, done: int) -> Optional[Any]:
        """The new phase's reference when ``done`` line steps move the run into it, else None."""
        j = self.current
        while j < len(self.phases) - 1 and done / self.total >= self.phases[j][0]:
            j += 1
        if j == self.current:
            return None
        self.current = j
        return self.phases[j][1]
