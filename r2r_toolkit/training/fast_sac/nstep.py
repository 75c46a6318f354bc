"""n-step returns for the batched SAC: a window of the last n transitions of every run.

The critic's target for a stored transition starting at step s becomes::

    y = sum_{k<K} gamma^k r_{s+k} + gamma^K (1 - d_{s+K-1}) V(s_{s+K})

with K = n, or fewer where the episode ends (terminates or times out) within the window; ``d`` is
1 only for a termination, so a time-out still bootstraps from its real final observation. The
update computes ``r + (1 - done) gamma V(next_obs)``; the window stores ``r = sum gamma^k r`` and
``done = 1 - gamma^(K-1) (1 - d)``, which is that target exactly, without changing the update or its
kernels. With n = 1 it stores each transition as it comes (the one-step target, SB3's).

Every step emits exactly one transition per run: the one that started n - 1 steps earlier, whose
window (cut at the end of its episode) is complete by then. So the buffer gets one row per run per
step, and its first n - 1 steps are held back (the last n - 1 of a run are never stored).
"""

from __future__ import annotations

from typing import Optional

import numpy as np


class NStepWindow:
    """The last ``n`` transitions of E runs, turned into n-step transitions.

    Parameters
    ----------
    n_runs : int
        E.
    n : int
        Steps per return (>= 1).
    gamma : float
        Discount per step.
    obs_dim, act_dim : int
    """

    def __init__(self, n_runs: int, n: int, gamma: float, obs_dim: int, act_dim: int):
        if int(n) < 1:
            raise ValueError(f"n_step={n}: must be an integer >= 1")
        self.E, self.n, self.gamma = int(n_runs), int(n), float(gamma)
        E, n = self.E, self.n
        self.obs = np.zeros((n, E, obs_dim), np.float32)
        self.action = np.zeros((n, E, act_dim), np.float32)
        self.reward = np.zeros((n, E), np.float32)
        self.next_obs = np.zeros((n, E, obs_dim), np.float32)
        self.done = np.zeros((n, E), np.float32)
        self.finished = np.zeros((n, E), bool)
        self.count = 0  # transitions pushed so far

    def push(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
             done: np.ndarray, finished: np.ndarray) -> Optional[tuple[np.ndarray, ...]]:
        """Add one step of every run; return the n-step transition that is complete, if any.

        Parameters
        ----------
        obs, next_obs : (E, obs_dim) ; action : (E, act_dim)
        reward : (E,)
            The critic's per-step reward.
        done : (E,)
            1 where the step terminated the episode.
        finished : (E,) of bool
            True where the episode ended at this step (terminated or timed out).

        Returns
        -------
        (obs, action, reward, next_obs, done) of shapes (E, ...), float32, or None for the
        first n - 1 steps.
        """
        n, slot = self.n, self.count % self.n
        self.obs[slot], self.action[slot], self.reward[slot] = obs, action, reward
        self.next_obs[slot], self.done[slot], self.finished[slot] = next_obs, done, finished
        self.count += 1
        if self.count < n:
            return None
        start = self.count % n  # the oldest slot: the transition that started n - 1 steps ago
        E = self.E
        ret = np.zeros(E, np.float64)
        disc = np.ones(E, np.float64)  # gamma^k while the window is open
        open_ = np.ones(E, bool)
        last = np.full(E, (start + n - 1) % n)
        for k in range(n):
            s = (start + k) % n
            ret += np.where(open_, disc * self.reward[s], 0.0)
            ends = open_ & self.finished[s]
            last = np.where(ends, s, last)
            open_ &= ~self.finished[s]
            disc = np.where(open_, disc * self.gamma, disc)
        # disc is gamma^(K-1) for the windows that closed, gamma^n for those still open
        disc = np.where(open_, disc / self.gamma, disc)
        rows = np.arange(E)
        done = 1.0 - disc * (1.0 - self.done[last, rows])
        return (self.obs[start].copy(), self.action[start].copy(), ret.astype(np.float32),
                self.next_obs[last, rows], done.astype(np.float32))

    def state_dict(self) -> dict:
        return {k: getattr(self, k).copy() for k in ("obs", "action", "reward", "next_obs", "done", "finished")} | {
            "count": self.count}

    def load_state_dict(self, d: dict) -> None:
        for k in ("obs", "action", "reward", "next_obs", "done", "finished"):
            getattr(self, k)[...] = np.asarray(d[k])
        self.count = int(d["count"])
