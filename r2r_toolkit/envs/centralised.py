"""The paper's single-agent MDP: a centralised Gymnasium view of the per-roller env."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from r2r_toolkit.envs.parallel import R2RParallelEnv
from r2r_toolkit.task import TERMINATION_REASONS


class CentralisedR2REnv(gym.Env):
    """One policy drives every roller: the paper's MDP (Sec. 2.3), ``R2R-v0``.

    **Action**: ``Box(-1, 1, (N,), float32)``, normalised torques a_t. The line receives
    a~_t = beta a_t + (1 - beta) a~_{t-1} (beta = 0.7) plus noise w ~ N(0, 0.05^2), scaled by
    u_scale = 2 N m, around the feed-forward torque of the current reference (residual mode).

    **Observation**: ``Box(-50, 50, (7N+1,), float32)``:

    ==========  ===============================================  =========
    slice       feature                                          unit
    ==========  ===============================================  =========
    [0, N)      (T - 30) / 40                                    N / N
    [N, 2N)     (v - 0.01) / 0.02                                m/s / m/s
    [2N, 3N)    (T_ref - 30) / 40
    [3N, 4N)    (v_ref - 0.01) / 0.02
    [4N, 5N)    e_T = (T_ref - T) / 40
    [5N, 6N)    e_v = (v_ref - v) / 0.02
    [6N, 7N)    previous filtered action a~_{t-1}
    7N          episode progress k / 500
    ==========  ===============================================  =========

    **Reward**: Eq. 4 of the paper, lambda [-w_T MSE_T - w_v MSE_v - w_c ||a~||^2
    - w_s ||a~_t - a~_{t-1}||^2 - w_viol V(T) + w_succ 1{success}], lambda = 0.01; at most 0.01
    per step, 5.0 per 500-step episode.

    **Start**: the equilibrium of the reference at t = 0 (30 N, v_0 = 0.01 m/s by default).

    **Episode end**: termination on a non-finite state or one outside the hard limits
    (``info["termination"]`` says which); truncation after 500 steps (5 s).

    **Info**: ``success`` (every span within the success band), ``torque`` [N m] applied,
    ``reward_terms`` (the fields of the step's :class:`~r2r_toolkit.task.reward.RewardTerms` as a
    dict of (1, N) arrays; ``reward_contributions(spec, RewardTerms(**d))`` gives each term's
    share of the reward).

    Parameters
    ----------
    parallel_env : R2RParallelEnv, optional
        The per-roller env to wrap; built from ``**kwargs`` when omitted.
    **kwargs
        Plant, task and reference options (see :func:`r2r_toolkit.envs.factory.build_line_task`).
    """

    metadata = {"render_modes": []}

    def __init__(self, parallel_env: Optional[R2RParallelEnv] = None, render_mode: Optional[str] = None,
                 **kwargs: Any):
        self.par = parallel_env if parallel_env is not None else R2RParallelEnv(
            render_mode=render_mode, **kwargs)
        self.line = self.par.line
        n = self.line.n
        self.observation_space = self.par.state_space
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self.par.reset_with_generator(self.np_random, options)
        return self.par.state(), {}

    def step(self, action):
        res = self.par.step_line(np.asarray(action).reshape(1, -1))
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        info = {"success": bool(res.terms.success[0].all()), "torque": res.torque[0],
                "reward_terms": vars(res.terms)}  # the arrays already computed: nothing added to the step
        if term:
            info["termination"] = TERMINATION_REASONS[int(res.termination[0])]
        return res.obs[0], float(res.reward[0]), term, trunc, info

    def set_reference(self, reference) -> None:
        """Hand the env a new reference or distribution, used from the next reset on."""
        self.line.set_reference(reference)
