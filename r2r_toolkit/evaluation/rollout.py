"""Seeded rollouts: every controller sees the same initial states and noise sequences.

Episode e of a case always resets the env with the seed ``episode_seed(case_seed, e)``
(derived with :class:`numpy.random.SeedSequence`), whatever the controller; the env draws the
whole episode's noise at reset from that generator, so the disturbances do not depend on the
actions either.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from r2r_toolkit.controllers.base import Controller


def episode_seed(case_seed: int, episode: int) -> int:
    """The env seed of episode ``episode`` of a case with seed ``case_seed``."""
    return int(np.random.SeedSequence([int(case_seed), int(episode)]).generate_state(1)[0])


@dataclass
class Trajectories:
    """Recorded episodes (E episodes, K steps, N sections; SI units).

    Step k runs from t = k dt to (k + 1) dt. ``T[:, k]``/``v[:, k]`` are the state at t = k dt
    (index 0 is the start, so K + 1 samples); ``T_ref[:, k]``/``v_ref[:, k]`` the reference in
    force during step k; ``action`` the controller output a_k, ``applied`` the filtered
    normalised action a~_k that reached the plant (before noise), ``torque`` [N m] the torque
    including feed-forward and noise, ``reward`` the env reward of step k. Steps after an early
    termination are NaN; ``length[e]`` is the number of steps episode e ran.
    """

    controller: str
    dt: float
    T: np.ndarray
    v: np.ndarray
    T_ref: np.ndarray
    v_ref: np.ndarray
    action: np.ndarray
    applied: np.ndarray
    torque: np.ndarray
    reward: np.ndarray
    length: np.ndarray
    terminated: np.ndarray
    act_time: np.ndarray  # (E, K) wall time of controller.act [s]
    seeds: np.ndarray
    stats: list = field(default_factory=list)

    @property
    def n_episodes(self) -> int:
        return self.T.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        """The numeric fields, for ``np.savez``."""
        keys = ("T", "v", "T_ref", "v_ref", "action", "applied", "torque", "reward", "length",
                "terminated", "act_time", "seeds")
        return {k: getattr(self, k) for k in keys}


def rollout(env, controller: Controller, n_episodes: int, case_seed: int) -> Trajectories:
    """Run ``controller`` on a :class:`~r2r_toolkit.envs.CentralisedR2REnv` for ``n_episodes``.

    Parameters
    ----------
    env : CentralisedR2REnv
        The env (its reference is the case's).
    controller : Controller
    n_episodes : int
    case_seed : int
        Episode e is reset with ``episode_seed(case_seed, e)``.
    """
    line = env.line
    K, N = line.spec.max_steps, line.n
    E = int(n_episodes)
    nan = lambda *s: np.full(s, np.nan)  # noqa: E731
    T, v = nan(E, K + 1, N), nan(E, K + 1, N)
    T_ref, v_ref, act, app, tq = (nan(E, K, N) for _ in range(5))
    rew, at = nan(E, K), nan(E, K)
    length = np.zeros(E, dtype=np.int64)
    term = np.zeros(E, dtype=bool)
    seeds = np.array([episode_seed(case_seed, e) for e in range(E)], dtype=np.uint64)
    stats = []
    for e in range(E):
        obs, _ = env.reset(seed=int(seeds[e]))
        controller.reset()
        if controller.uses_schedule:  # a known recipe: the episode's whole reference, as the line holds it
            from r2r_toolkit.controllers.mpc_qp import KnownSchedule

            controller.set_schedule(KnownSchedule(line.T_ref[0].copy(), line.v_ref[0].copy(), line.u_ff[0].copy(),
                                                  line.v0[0].copy()))
        T[e, 0], v[e, 0] = line.T[0], line.v[0]
        for k in range(K):
            T_ref[e, k], v_ref[e, k] = line.T_ref[0, k], line.v_ref[0, k]
            t0 = time.perf_counter()
            a = np.asarray(controller.act(obs), dtype=np.float64).reshape(N)
            at[e, k] = time.perf_counter() - t0
            obs, r, terminated, truncated, info = env.step(a)
            act[e, k], app[e, k], tq[e, k], rew[e, k] = a, line.a_filt[0], info["torque"], r
            T[e, k + 1], v[e, k + 1] = line.T[0], line.v[0]
            length[e] = k + 1
            if terminated:
                term[e] = True
                break
            if truncated:
                break
        stats.append(controller.stats())
    return Trajectories(controller.name, line.params.dt, T, v, T_ref, v_ref, act, app, tq, rew, length,
                        term, at, seeds, stats)
