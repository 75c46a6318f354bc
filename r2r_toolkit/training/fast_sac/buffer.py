"""A preallocated replay buffer of E runs: torch tensors with a leading run axis.

Transitions are stored as SB3 stores them with ``handle_timeout_termination=True``: ``done`` is
1 only for a *termination*; a time-out (truncation) keeps ``done = 0`` so the target
bootstraps from the real final observation, which is what ``next_obs`` holds.
"""

from __future__ import annotations

from typing import Sequence

import torch


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions per run, sampled uniformly per run.

    Parameters
    ----------
    n_runs : int
        E.
    capacity : int
        Transitions kept per run (the oldest is overwritten).
    obs_dim, act_dim : int
    batch_size : int
        Size of the batches :meth:`sample` writes into its preallocated output tensors.
    """

    FIELDS = ("obs", "action", "reward", "next_obs", "done")

    def __init__(self, n_runs: int, capacity: int, obs_dim: int, act_dim: int, batch_size: int):
        E, C = int(n_runs), int(capacity)
        if C < 1 or batch_size < 1:
            raise ValueError(f"buffer_size={capacity}, batch_size={batch_size}: both must be >= 1")
        self.E, self.capacity, self.batch_size = E, C, int(batch_size)
        self.obs = torch.zeros(E, C, obs_dim)
        self.action = torch.zeros(E, C, act_dim)
        self.reward = torch.zeros(E, C)
        self.next_obs = torch.zeros(E, C, obs_dim)
        self.done = torch.zeros(E, C)
        self.pos, self.size = 0, 0
        B = self.batch_size
        self.out = {"obs": torch.zeros(E, B, obs_dim), "action": torch.zeros(E, B, act_dim),
                    "reward": torch.zeros(E, B), "next_obs": torch.zeros(E, B, obs_dim),
                    "done": torch.zeros(E, B)}
        self._idx = torch.zeros(E, B, dtype=torch.int64)
        self._offset = (torch.arange(E) * C)[:, None]
        self._flat = torch.zeros(E * B, dtype=torch.int64)

    def add(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor, next_obs: torch.Tensor,
            done: torch.Tensor) -> None:
        """Store one transition of every run: ``obs`` (E, obs_dim), ``reward``/``done`` (E,)."""
        p = self.pos
        self.obs[:, p] = obs
        self.action[:, p] = action
        self.reward[:, p] = reward
        self.next_obs[:, p] = next_obs
        self.done[:, p] = done
        self.pos = (p + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, generators: Sequence[torch.Generator]) -> dict[str, torch.Tensor]:
        """Uniform indices per run (run e from ``generators[e]``); return the output tensors."""
        if self.size == 0:
            raise RuntimeError("ReplayBuffer.sample: the buffer is empty")
        for e, g in enumerate(generators):
            torch.randint(0, self.size, (self.batch_size,), generator=g, out=self._idx[e])
        torch.add(self._idx, self._offset, out=self._idx)
        flat = self._idx.view(-1)
        for name in self.FIELDS:
            src = getattr(self, name)
            src = src.view(self.E * self.capacity, *src.shape[2:])
            dst = self.out[name]
            torch.index_select(src, 0, flat, out=dst.view(self.E * self.batch_size, *dst.shape[2:]))
        return self.out

    def state_dict(self) -> dict:
        """The filled part of the buffer and its position."""
        n = self.size
        return {"pos": self.pos, "size": n, **{k: getattr(self, k)[:, :n].clone() for k in self.FIELDS}}

    def load_state_dict(self, d: dict) -> None:
        n = int(d["size"])
        for k in self.FIELDS:
            getattr(self, k)[:, :n] = d[k]
        self.pos, self.size = int(d["pos"]), n
