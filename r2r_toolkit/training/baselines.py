"""The baselines a learner is measured against during training, on its own selection episodes.

A learning curve alone says whether a policy got better; beside the tuned LQR and the
feed-forward scored on the *same* episodes (the same reference draws, initial states and noise)
it says whether it is any good: the curve should reach the LQR and, once there, never fall below
the feed-forward. :func:`selection_returns` gives both numbers for one set of episodes;
:func:`curve_holds` checks that criterion on a finished curve.
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

import numpy as np

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import LineTask, TaskSpec

#: the baselines scored on the selection episodes: their conf/controller names
SELECTION_BASELINES = ("lqr", "feedforward")


def _controller(name: str, plant: PlantParams, spec: TaskSpec):
    from omegaconf import OmegaConf

    from r2r_toolkit.controllers.factory import build_controller, controller_yaml

    node = OmegaConf.create(OmegaConf.to_container(controller_yaml(name), resolve=True))
    return build_controller(node, plant, spec, name)


def policy_returns(line: LineTask, act: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator,
                   on_step: Optional[Callable[[Any, np.ndarray], None]] = None) -> np.ndarray:
    """Undiscounted return of each of ``line.n_envs`` episodes under ``act``.

    Parameters
    ----------
    line : LineTask
        ``n_envs`` episodes at once, reset here from ``rng``.
    act : callable
        Observations (n_envs, 7N+1) -> actions (n_envs, N) (clipped to [-1, 1] here).
    rng : numpy.random.Generator
        The episodes' generator (reference draws, initial states, noise).
    on_step : callable, optional
        ``on_step(result, alive)`` after every step: the line's step result and which episodes were
        still running when it was taken (for what else a caller sums over the episodes).

    Returns
    -------
    numpy.ndarray
        (n_envs,) returns (reward per step summed over the episode, to its end or termination).
    """
    obs = line.reset(rng)
    ret, alive = np.zeros(line.n_envs), np.ones(line.n_envs, bool)
    for _ in range(line.spec.max_steps):
        res = line.step(np.clip(np.asarray(act(obs), np.float64), -1.0, 1.0))
        ret += np.where(alive, res.reward, 0.0)
        if on_step is not None:
            on_step(res, alive)
        alive &= ~(res.terminated | res.truncated)
        obs = res.obs
        if not alive.any():
            break
    return ret


def episode_returns(line: LineTask, controllers: Sequence[Any], rng: np.random.Generator) -> np.ndarray:
    """:func:`policy_returns` with episode i driven by ``controllers[i]`` (a controller keeps
    per-episode state; each is reset first)."""
    for c in controllers:
        c.reset()
    return policy_returns(line, lambda obs: np.stack([np.asarray(c.act(o), np.float64)
                                                      for c, o in zip(controllers, obs, strict=True)]), rng)


def selection_returns(plant: PlantParams, spec: TaskSpec, reference: Any, n_episodes: int,
                      rng: np.random.Generator,
                      names: Sequence[str] = SELECTION_BASELINES) -> dict[str, float]:
    """Mean return of each baseline (``conf/controller/<name>``, designed for ``plant``) on the
    ``n_episodes`` episodes that ``rng`` draws for ``reference``; every baseline sees the same
    episodes (``rng`` is copied for each)."""
    out = {}
    state = rng.bit_generator.state
    for name in names:
        gen = np.random.default_rng()
        gen.bit_generator.state = state
        line = LineTask(plant, spec, reference, n_envs=int(n_episodes))
        ctrls = [_controller(name, plant, spec) for _ in range(int(n_episodes))]
        out[name] = float(episode_returns(line, ctrls, gen).mean())
    return out


class ControllerAsSB3Policy:
    """A toolkit controller behind SB3's ``predict`` (one controller per env of a VecEnv), so
    ``evaluate_policy`` scores it on exactly the episodes it scores the learner on."""

    def __init__(self, controllers: Sequence[Any]) -> None:
        self.controllers = list(controllers)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(obs)
        if episode_start is not None:
            for c, start in zip(self.controllers, np.asarray(episode_start).reshape(-1), strict=True):
                if start:
                    c.reset()
        act = np.stack([np.asarray(c.act(o), np.float32) for c, o in zip(self.controllers, obs, strict=True)])
        return act, None


def sb3_selection_returns(eval_env: Any, seed: int, n_episodes: int,
                          names: Sequence[str] = SELECTION_BASELINES) -> dict[str, float]:
    """Mean return of each baseline on an SB3 VecEnv's selection episodes (the env re-seeded with
    ``seed`` first, as the learner's evaluation does)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    line = eval_env.get_attr("line")[0]
    out = {}
    for name in names:
        eval_env.seed(seed)
        ctrls = [_controller(name, line.design_params, line.spec) for _ in range(eval_env.num_envs)]
        rewards, _ = evaluate_policy(ControllerAsSB3Policy(ctrls), eval_env, n_eval_episodes=n_episodes,
                                     deterministic=True, return_episode_rewards=True)
        out[name] = float(np.mean(rewards))
    return out


def curve_holds(curve: Sequence[dict], reach: str = "lqr_eval_reward",
                floor: str = "feedforward_eval_reward") -> dict[str, Optional[float]]:
    """Whether a learning curve holds: once its evaluation reward first reaches the LQR's (on the
    same episodes), no later evaluation falls below the feed-forward's.

    Parameters
    ----------
    curve : sequence of dict
        Rows with ``timesteps``, ``eval_mean_reward`` and the baselines' columns.

    Returns
    -------
    dict
        ``reached_at`` (timestep, None if never), ``worst_after`` (lowest evaluation reward from
        then on), ``floor_at_worst`` (the feed-forward's reward on that row's episodes),
        ``holds`` (True, False, or None where the LQR was never reached).
    """
    num: Callable[[Any], float] = lambda x: float("nan") if x in (None, "") else float(x)  # noqa: E731
    rows = [r for r in curve if np.isfinite(num(r.get(reach)))]
    start = next((i for i, r in enumerate(rows) if num(r["eval_mean_reward"]) >= num(r[reach])), None)
    if start is None:
        return {"reached_at": None, "worst_after": None, "floor_at_worst": None, "holds": None}
    after = rows[start:]
    worst = min(after, key=lambda r: num(r["eval_mean_reward"]) - num(r[floor]))
    return {"reached_at": int(num(rows[start]["timesteps"])), "worst_after": num(worst["eval_mean_reward"]),
            "floor_at_worst": num(worst[floor]),
            "holds": bool(all(num(r["eval_mean_reward"]) >= num(r[floor]) for r in after))}
