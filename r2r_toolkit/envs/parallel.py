"""PettingZoo parallel env: every driven roller of the line is an agent."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from r2r_toolkit.envs.factory import build_line_task
from r2r_toolkit.task import LOCAL_OBS_SIZE, TERMINATION_REASONS, local_observation


class R2RParallelEnv(ParallelEnv):
    """N-section web line with one agent per roller (``roller_1`` ... ``roller_N``).

    Roller i drives span i+1 and is pulled back by span i (span i lies between rollers i-1 and
    i). All agents act at once every control period dt (0.01 s).

    **Action** (per agent): ``Box(-1, 1, (1,))``, the normalised torque. In the default
    ``action_mode="residual"`` the torque is u_ff,i(reference) + u_scale (a~_i + w_i) [N m],
    where a~ is the EMA-filtered action (beta = 0.7) and w ~ N(0, 0.05^2) is process noise.

    **Observation** (per agent, 12 features, float32, normalised as the centralised one):

    ====  ==========================================================
    idx   feature
    ====  ==========================================================
    0-2   tension of spans i-1, i, i+1: (T - 30 N) / 40 N (0 if absent)
    3-5   tension errors (T_ref - T) / 40 N of the same spans (0 if absent)
    6     velocity of roller i: (v - 0.01 m/s) / 0.02 m/s
    7-8   tension reference of span i and velocity reference of roller i
    9     velocity error (v_ref - v) / 0.02 m/s
    10    previous filtered action a~_{t-1}
    11    episode progress k / max_steps
    ====  ==========================================================

    **Reward** of agent i: (1 - local_ratio) r_line + local_ratio r_i, where r_line is the
    paper's Eq. 4 for the whole line and r_i the same terms for span i and roller i only.

    **State** (``state()``): the paper's centralised 7N+1 observation (for a central critic).

    **Start**: the equilibrium of the reference at t = 0. **Termination**: a tension or
    velocity outside the hard limits, or a non-finite state (``infos[a]["termination"]``).
    **Truncation**: after ``max_steps`` (500) steps.

    Parameters
    ----------
    local_ratio : float
        Weight of the local reward in [0, 1] (0: every agent gets the line reward).
    **kwargs
        Plant, task and reference options, see :func:`r2r_toolkit.envs.factory.build_line_task`.
    """

    metadata = {"name": "r2r_parallel_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, local_ratio: float = 0.0, render_mode: Optional[str] = None, **kwargs: Any):
        if not 0.0 <= local_ratio <= 1.0:
            raise ValueError(f"local_ratio={local_ratio!r}: must be in [0, 1]")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: this env has no render modes")
        self.render_mode = None
        self.local_ratio = float(local_ratio)
        self.line = build_line_task(n_envs=1, **kwargs)
        n = self.line.n
        self.possible_agents = [f"roller_{i + 1}" for i in range(n)]
        self.agents: list[str] = []
        clip = self.line.spec.obs_clip
        self._obs_spaces = {
            a: spaces.Box(-clip, clip, (LOCAL_OBS_SIZE,), np.float32) for a in self.possible_agents
        }
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (1,), np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(-clip, clip, (self.line.obs_size,), np.float32)
        self.np_random, _ = seeding.np_random(None)
        self._obs = np.zeros((1, self.line.obs_size), np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    def _local(self) -> dict[str, np.ndarray]:
        loc = local_observation(self._obs, self.line.n)[0]
        return {a: loc[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        return self.reset_with_generator(self.np_random, options)

    def reset_with_generator(self, rng: np.random.Generator, options: Optional[dict] = None):
        """Reset drawing from ``rng`` (the centralised wrapper shares its own generator).

        ``options`` may hold ``"reference"``: a reference for this and later episodes.
        """
        if options and "reference" in options:
            from r2r_toolkit.task import reference_from_dict

            ref = options["reference"]
            self.line.set_reference(reference_from_dict(ref) if isinstance(ref, dict) else ref)
        self._obs = self.line.reset(rng)
        self.agents = self.possible_agents[:]
        return self._local(), {a: {} for a in self.agents}

    def agent_actions(self, actions: Any) -> np.ndarray:
        """The (1, N) action array of a ``{agent: action}`` dict, as strictly as the Gymnasium env.

        Every live agent needs one number (a scalar or a one-element array of int/float dtype);
        an unknown agent, a missing one, a string, an empty or a longer array is refused with
        :class:`~r2r_toolkit.task.line_task.ActionError` (a ValueError); NaN, inf and values
        outside [-1, 1] are refused by the line's own check.
        """
        from r2r_toolkit.task.line_task import ActionError

        if not isinstance(actions, dict):
            raise ActionError(f"actions: expected a dict {{agent: action}}, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise ActionError(f"actions: unknown agent {unknown[0]!r}; agents: {', '.join(self.possible_agents)}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ActionError(f"actions: missing an action for {missing[0]!r}")
        row = []
        for ag in self.possible_agents:
            v = np.asarray(actions[ag])
            if v.dtype.kind not in "iuf":
                raise ActionError(f"actions[{ag!r}]={actions[ag]!r}: must be a number (dtype {v.dtype} given)")
            if v.size != 1:
                raise ActionError(f"actions[{ag!r}]: {v.size} values of shape {v.shape}; expected one (shape (1,))")
            row.append(float(v.reshape(-1)[0]))
        return np.array([row], dtype=np.float64)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended: call reset() first")
        res = self.step_line(self.agent_actions(actions))
        r_line = float(res.reward[0])
        mixed = (1.0 - self.local_ratio) * r_line + self.local_ratio * res.local_reward[0]
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        reason = TERMINATION_REASONS[int(res.termination[0])]
        success = res.terms.success[0]
        infos = {
            ag: {"line_reward": r_line, "success": bool(success[i]), "termination": reason,
                 "torque": float(res.torque[0, i])}
            for i, ag in enumerate(self.possible_agents)
        }
        obs = self._local()
        rewards = {ag: float(mixed[i]) for i, ag in enumerate(self.possible_agents)}
        terms = {ag: term for ag in self.possible_agents}
        truncs = {ag: trunc for ag in self.possible_agents}
        return obs, rewards, terms, truncs, infos

    def step_line(self, action: np.ndarray):
        """Step the whole line with a (1, N) action array; return the core's StepResult.

        The centralised wrapper steps through here, so both views share one state.
        """
        if not self.agents:
            raise RuntimeError("step() called after the episode ended: call reset() first")
        res = self.line.step(action)
        self._obs = res.obs
        if res.terminated[0] or res.truncated[0]:
            self.agents = []
        return res

    def state(self) -> np.ndarray:
        return self._obs[0].copy()

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None
