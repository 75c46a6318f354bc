"""Scoring a PPO policy on a case's seeded episodes, and the evaluation curve kept during training."""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec, local_observation
from r2r_toolkit.training.checkpoint import atomic_write_bytes

VALIDATION_SEED_OFFSET = 100000  # seeds of the episodes that choose the kept policy (not the test ones)


def nominal_score(controller: Controller, plant: PlantParams, spec: TaskSpec, reference: Any,
                  n_episodes: int, seed: int) -> float:
    """Mean episode reward of ``controller`` over ``n_episodes`` seeded episodes of a case."""
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.evaluation.rollout import rollout

    env = CentralisedR2REnv(plant=plant, task=spec, reference=reference)
    tr = rollout(env, controller, n_episodes, seed)
    return float(np.nanmean(np.nansum(tr.reward, axis=1)))


def torch_score(policy: Any, plant: PlantParams, spec: TaskSpec, reference: Any, n_episodes: int,
                seed: int, view: str = "centralised") -> np.ndarray:
    """Episode rewards of a deterministic policy on the batched torch line, same episodes as :func:`nominal_score`.

    Episode e is drawn from the generator that ``CentralisedR2REnv.reset(seed=episode_seed(seed, e))``
    uses, so the references, noise and start state are those of the numpy evaluation; all
    episodes then run as one batch (float64 state, as the numpy core).

    Parameters
    ----------
    policy : callable
        Maps observations (E, obs_dim) float32 to actions (E, num_actions): the TorchScript
        export or ``runner.get_inference_policy()``'s model applied to the ``policy`` group.
    view : {"centralised", "per_roller"}
        Which observation the policy takes.

    Returns
    -------
    ndarray (n_episodes,)
        Sum of the line reward over each episode (until termination or the time limit).
    """
    from gymnasium.utils import seeding

    from r2r_toolkit.envs.torch_line import TorchLineTask
    from r2r_toolkit.evaluation.rollout import episode_seed

    E, n = int(n_episodes), plant.n_sections
    task = TorchLineTask(plant, spec, reference, E, dtype=torch.float64)
    for e in range(E):
        mask = np.zeros(E, dtype=bool)
        mask[e] = True
        task.reset(seeding.np_random(episode_seed(seed, e))[0], mask)
    obs = task.observation()
    total = torch.zeros(E, dtype=torch.float64)
    alive = torch.ones(E, dtype=torch.bool)
    with torch.inference_mode():
        for _ in range(spec.max_steps):
            x = local_observation(obs, n).reshape(E * n, -1) if view == "per_roller" else obs
            a = policy(x).reshape(E, n).to(torch.float64).clamp(-1.0, 1.0)
            res = task.step(torch.where(alive[:, None], a, torch.zeros_like(a)))
            total += torch.where(alive, res.reward, torch.zeros_like(res.reward))
            alive &= ~res.terminated
            obs = res.obs
    return total.numpy()


class EvalTracker:
    """Scores the deterministic policy on the evaluation case every ``every`` PPO updates.

    It wraps ``runner.alg.update``: after update i (1-based) with ``i % every == 0`` or
    ``i == iters`` the current actor (normaliser included, through ``as_jit()``) plays the
    case's seeded episodes on the batched torch line (:func:`torch_score`, the same episodes as
    ``r2r eval``). No torch random numbers are drawn, so a run with and without the tracker
    trains identically. Rows: iteration (1-based updates done), env_steps, wall_s (training
    wall time so far, the scoring itself excluded), score (mean episode reward on the case's
    own seeds, the ``r2r eval`` episodes) and validation_score (the same case on seeds
    ``seed + VALIDATION_SEED_OFFSET``: other noise, used to pick the best policy, so the
    choice never looks at the test episodes); the CSV
    (``eval_curve.csv``) is rewritten after each scoring.
    """

    def __init__(self, runner: Any, env: Any, plant: PlantParams, spec: TaskSpec, reference: Any,
                 n_episodes: int, seed: int, every: int, iters: int, t0: float,
                 path: Optional[Path] = None) -> None:
        self.rows: list[dict] = []
        self.eval_time = 0.0
        self.t0 = t0
        self.done = 0  # updates done
        self.best: Optional[tuple] = None  # (validation score, iteration, as_jit() actor)
        if every <= 0 or n_episodes <= 0:
            return
        update, steps = runner.alg.update, int(runner.cfg["num_steps_per_env"]) * env.lines

        def tracked_update(*args: Any, **kwargs: Any) -> Any:
            result = update(*args, **kwargs)
            self.done += 1
            done = self.done
            if done % every == 0 or done == iters:
                t = time.perf_counter()
                pol = runner.alg.get_policy().as_jit().to("cpu").eval()
                score = float(np.mean(torch_score(pol, plant, spec, reference, n_episodes, seed, env.view)))
                val = float(np.mean(torch_score(pol, plant, spec, reference, n_episodes, seed + VALIDATION_SEED_OFFSET,
                                                env.view)))
                self.rows.append({"iteration": done, "env_steps": done * steps,
                                  "wall_s": t - self.t0 - self.eval_time, "score": score, "validation_score": val})
                if self.best is None or val > self.best[0]:
                    self.best = (val, done, pol)
                self.eval_time += time.perf_counter() - t
                if path is not None:
                    self.write(path)
            return result

        runner.alg.update = tracked_update

    def wall(self) -> float:
        """Training wall time so far [s], the scoring excluded."""
        return time.perf_counter() - self.t0 - self.eval_time

    def state(self) -> dict:
        """Rows, counters and the best policy as (score, iteration, state dict): tensors, no modules."""
        best = None if self.best is None else (self.best[0], self.best[1], self.best[2].state_dict())
        return {"rows": list(self.rows), "eval_time": self.eval_time, "done": self.done, "wall": self.wall(),
                "best": best}

    def load_state(self, d: dict, runner: Any = None) -> None:
        """Continue from :meth:`state`: rows, best policy, update count and wall-time clock.

        The best policy is rebuilt as ``runner``'s ``as_jit()`` actor with the saved weights.
        """
        self.rows, self.eval_time, self.done = list(d["rows"]), float(d["eval_time"]), int(d["done"])
        self.t0 = time.perf_counter() - float(d["wall"]) - self.eval_time
        if d["best"] is not None:
            val, it, weights = d["best"]
            pol = runner.alg.get_policy().as_jit().to("cpu").eval()
            pol.load_state_dict(weights)
            self.best = (float(val), int(it), pol)

    def first_above(self, threshold: float) -> Optional[dict]:
        """The first row whose score exceeds ``threshold`` (None if none does)."""
        return next((r for r in self.rows if r["score"] > threshold), None)

    def write(self, path: Path) -> None:
        if not self.rows:
            return
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(self.rows[0]))
        w.writeheader()
        w.writerows(self.rows)
        atomic_write_bytes(path, buf.getvalue().encode())
