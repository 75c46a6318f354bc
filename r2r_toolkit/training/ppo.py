"""rsl-rl PPO on the batched torch line: thousands of lines per update, CPU or GPU.

:func:`train_ppo` builds an :class:`~r2r_toolkit.envs.rsl_rl_env.R2RVecEnv` (centralised or
per-roller view) with the curriculum of ``conf/curriculum/`` switched inside the env by
training progress, runs rsl-rl's ``OnPolicyRunner``, and leaves in the run folder:

=========================  =================================================================
``learning_curve.csv``     one row per PPO iteration: env steps, mean training episode
                           reward, losses, action std, curriculum phase, steps/s
``checkpoints/model_*.pt`` rsl-rl checkpoints (actor, critic, optimiser), written atomically
``policy.pt``/``.json``    the deterministic actor as plain tensors plus its JSON architecture, loaded by
                           :class:`~r2r_toolkit.controllers.ppo_policy.PPOPolicyController` (a :class:`Controller`, for ``r2r eval``):
                           with ``algo.keep_best`` the scoring with the best validation score
                           (case episodes on other seeds), else the last; ``policy_last.pt``
                           is always the last
``eval_curve.csv``         with ``algo.eval_interval`` > 0: the deterministic policy's score on
                           the case (test and validation seeds) against env steps and wall time
``summary.json``           config, wall time, and the nominal-case score of the policy against
                           feed-forward only (same seeds)
=========================  =================================================================

Run from the shell with ``python -m r2r_toolkit.training.ppo [hydra overrides]``, e.g.
``python -m r2r_toolkit.training.ppo algo.num_envs=1024 algo.max_iterations=100``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np
import torch
from rsl_rl.utils.log_writer import LogWriter

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.controllers.ppo_policy import (
    ACTIVATIONS,
    POLICY_FILE,
    POLICY_FORMAT,
    POLICY_META,
    PPOConfigError,
    PPOPolicyController,
    load_weights_only,
)
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec, local_observation
from r2r_toolkit.training.checkpoint import atomic_write_bytes
from r2r_toolkit.training.safe_state import inside

PathLike = Union[str, Path]
VALIDATION_SEED_OFFSET = 100000  # seeds of the episodes that choose the kept policy (not the test ones)
ALGO_KEYS = ("learning_rate", "num_learning_epochs", "num_mini_batches", "clip_param", "gamma", "lam",
             "value_loss_coef", "entropy_coef", "max_grad_norm", "use_clipped_value_loss", "schedule",
             "desired_kl", "normalize_advantage_per_mini_batch")


# ------------------------------------------------------------------------------ files
# rsl-rl renamed some tags between releases (5.x "Loss/learning_rate", "Train/mean_reward";
# 6.x "Optimizer/learning_rate", "Training/mean_reward"): the CSV keeps one name for each.
_STABLE_COLUMNS = {
    "Loss/learning_rate": "learning_rate", "Optimizer/learning_rate": "learning_rate",
    "Train/mean_reward": "train_mean_reward", "Training/mean_reward": "train_mean_reward",
    "Train/mean_episode_length": "train_mean_episode_length",
    "Training/mean_episode_length": "train_mean_episode_length",
}


def column_name(tag: str) -> str:
    """CSV column for an rsl-rl scalar tag: a version-stable name, else the tag with ``/`` -> ``_``."""
    tag = tag.strip("/")
    return _STABLE_COLUMNS.get(tag, tag.replace("/", "_"))


class CsvLogWriter(LogWriter):
    """rsl-rl log writer that keeps every scalar of every iteration in one CSV (pandas reads it).

    rsl-rl builds it from ``cfg["logger"] = {"class_name": "r2r_toolkit.training.ppo:CsvLogWriter",
    "csv_path": ..., "steps_per_iteration": ...}``; the file is rewritten atomically after each
    iteration.
    """

    def __init__(self, log_dir: str, csv_path: str, steps_per_iteration: int = 0,
                 keep_until: Optional[int] = None) -> None:
        self.path = Path(csv_path)
        self.steps_per_iteration = int(steps_per_iteration)
        self.rows: dict[int, dict[str, float]] = {}
        self._last = None
        if keep_until is not None and self.path.is_file():  # a resumed run: rows up to its checkpoint
            with self.path.open(newline="") as f:
                for row in csv.DictReader(f):
                    it = int(row.pop("iteration"))
                    row.pop("env_steps", None)
                    if it <= keep_until:
                        self.rows[it] = {k: float(v) for k, v in row.items() if v != ""}

    def add_scalar(self, tag: str, scalar_value: Any, global_step: int) -> None:
        if tag.endswith("/time"):  # rsl-rl's wall-time-indexed duplicates
            return
        if self._last is not None and global_step != self._last:
            self.flush()
        self._last = global_step
        row = self.rows.setdefault(int(global_step), {})
        row[column_name(tag)] = float(scalar_value)

    def flush(self) -> None:
        cols = sorted({c for r in self.rows.values() for c in r})
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["iteration", "env_steps", *cols])
        for it in sorted(self.rows):
            r = self.rows[it]
            w.writerow([it, (it + 1) * self.steps_per_iteration, *[r.get(c, "") for c in cols]])
        atomic_write_bytes(self.path, buf.getvalue().encode())

    # the rest of rsl-rl's LogWriter interface
    def store_config(self, env_cfg: Any, train_cfg: dict) -> None:
        atomic_write_bytes(self.path.with_name("rsl_rl_cfg.json"),
                      json.dumps({"env": env_cfg, "train": train_cfg}, indent=2, default=str).encode())

    def save_model(self, model_path: str, it: int) -> None:
        pass

    def save_file(self, path: str) -> None:
        pass

    def save_video(self, video: Any, it: int) -> None:
        pass

    def stop(self) -> None:
        self.flush()


def _runner_class():
    from rsl_rl.runners import OnPolicyRunner

    class AtomicOnPolicyRunner(OnPolicyRunner):
        """OnPolicyRunner whose checkpoints are written through a temporary file and carry, as
        ``infos["r2r"]``, what a resumed run needs beyond rsl-rl's own state (``extra_state``)."""

        extra_state: Optional[Callable[[], dict]] = None

        def save(self, path: str, infos: Optional[dict] = None) -> None:
            if self.extra_state is not None:
                infos = {**(infos or {}), "r2r": self.extra_state()}
            tmp = f"{path}.{os.getpid()}.tmp"
            super().save(tmp, infos)
            os.replace(tmp, path)

        def load(self, path: str, load_cfg: Optional[dict] = None, strict: bool = True,
                 map_location: Optional[str] = None) -> dict:
            """rsl-rl's ``load`` reading the checkpoint with ``weights_only=True`` (it runs no code)."""
            loaded = load_weights_only(Path(path), map_location)
            if self.alg.load(loaded, load_cfg, strict):
                self.current_learning_iteration = loaded["iter"]
            return loaded["infos"]

    return AtomicOnPolicyRunner


# ------------------------------------------------------------------------------ config
def rsl_rl_train_cfg(algo: dict, steps_per_iteration: int, csv_path: str, keep_until: Optional[int] = None) -> dict:
    """The plain dict rsl-rl 5.5 expects (``OnPolicyRunner(env, train_cfg)``) from ``algo``."""
    alg = {"class_name": "PPO", **{k: algo["algorithm"][k] for k in ALGO_KEYS if k in algo["algorithm"]}}
    unknown = sorted(set(algo["algorithm"]) - set(ALGO_KEYS))
    if unknown:
        raise PPOConfigError(f"algo.algorithm.{unknown[0]}: unknown option; allowed: {', '.join(ALGO_KEYS)}")
    a, c = dict(algo["actor"]), dict(algo["critic"])
    init_std = float(a.pop("init_std", 1.0))
    learn_std = a.pop("learn_std", True)
    min_std = a.pop("min_std", None)
    a.pop("output_gain", None)
    if init_std <= 0:
        raise PPOConfigError(f"algo.actor.init_std={init_std}: must be > 0")
    if not isinstance(learn_std, bool):
        raise PPOConfigError(f"algo.actor.learn_std={learn_std!r}: must be true or false")
    if min_std is not None and not 0 < float(min_std) <= init_std:
        raise PPOConfigError(f"algo.actor.min_std={min_std}: must be null or in (0, init_std={init_std}]")
    model = lambda d: {"class_name": "MLPModel", "hidden_dims": list(d.get("hidden_dims", [128, 128])),  # noqa: E731
                       "activation": d.get("activation", "elu"),
                       "obs_normalization": bool(d.get("obs_normalization", True))}
    actor = model(a)
    actor["distribution_cfg"] = {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "log",
                                 "learn_std": learn_std}
    if min_std is not None:  # rsl-rl clamps the std to this range in every forward pass
        actor["distribution_cfg"]["std_range"] = (float(min_std), 1e6)
    return {
        "num_steps_per_env": int(algo["num_steps_per_env"]),
        "save_interval": int(algo["save_interval"]),
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": alg,
        "actor": actor,
        "critic": model(c),
        "logger": {"class_name": "r2r_toolkit.training.ppo:CsvLogWriter", "csv_path": csv_path,
                   "steps_per_iteration": steps_per_iteration,
                   **({} if keep_until is None else {"keep_until": int(keep_until)})},
        "check_for_nan": True,
    }


def _check_algo(algo: dict) -> None:
    checks = [
        ("num_envs", int(algo["num_envs"]) >= 1, "must be >= 1"),
        ("num_steps_per_env", int(algo["num_steps_per_env"]) >= 1, "must be >= 1"),
        ("max_iterations", int(algo["max_iterations"]) >= 1, "must be >= 1"),
        ("save_interval", int(algo["save_interval"]) >= 1, "must be >= 1"),
        ("view", algo["view"] in ("centralised", "per_roller"), "must be centralised or per_roller"),
        ("dtype", algo.get("dtype", "float32") in ("float32", "float64"), "must be float32 or float64"),
        ("local_ratio", 0.0 <= float(algo.get("local_ratio", 0.0)) <= 1.0, "must be in [0, 1]"),
    ]
    for name, ok, allowed in checks:
        if not ok:
            raise PPOConfigError(f"algo.{name}={algo[name]!r}: {allowed}")
    dev = str(algo["device"])
    if dev.startswith("cuda") and not torch.cuda.is_available():
        raise PPOConfigError(f"algo.device={dev!r}: CUDA is not available here; use device=cpu")


# ------------------------------------------------------------------------------ the exported actor
def plain_actor_data(model: Any) -> tuple[list, Optional[dict], dict]:
    """(layers, normaliser, tensors) of an rsl-rl ``as_jit()`` MLP actor: JSON plus plain tensors.

    Raises
    ------
    PPOConfigError
        The actor is not normaliser (empirical or none) + Linear/activation MLP + mean output.
    """
    layers, tensors = [], {}
    for i, m in enumerate(model.mlp):
        if isinstance(m, torch.nn.Linear):
            layers.append({"type": "linear", "in": m.in_features, "out": m.out_features})
            tensors[f"mlp.{i}.weight"] = m.weight.detach().cpu().clone()
            tensors[f"mlp.{i}.bias"] = m.bias.detach().cpu().clone()
        elif type(m).__name__ in ACTIVATIONS and type(m) is getattr(torch.nn, type(m).__name__):
            if type(m).__name__ in ("ELU", "CELU", "LeakyReLU") and getattr(m, "alpha", getattr(m, "negative_slope", None)) \
                    not in (1.0, 0.01):
                raise PPOConfigError(f"policy export: {m} has a non-default parameter")
            layers.append({"type": "activation", "name": type(m).__name__})
        else:
            raise PPOConfigError(f"policy export: layer {i} ({type(m).__name__}) is not Linear or a known activation")
    if type(model.deterministic_output).__name__ not in ("_IdentityDeterministicOutput", "Identity"):
        raise PPOConfigError(f"policy export: output {type(model.deterministic_output).__name__} is not the mean itself")
    norm = model.obs_normalizer
    if isinstance(norm, torch.nn.Identity):
        return layers, None, tensors
    if not all(hasattr(norm, k) for k in ("_mean", "_std", "eps")):
        raise PPOConfigError(f"policy export: observation normaliser {type(norm).__name__} is not supported")
    tensors["obs_normalizer.mean"] = norm._mean.detach().cpu().reshape(-1).clone()
    tensors["obs_normalizer.std"] = norm._std.detach().cpu().reshape(-1).clone()
    return layers, {"eps": float(norm.eps)}, tensors


def export_policy(runner: Any, env: Any, run_dir: PathLike, model: Any = None, name: str = POLICY_FILE,
                  extra: Optional[dict] = None) -> Path:
    """Write the deterministic actor as plain tensors plus its JSON architecture into ``run_dir``.

    ``model`` is an ``as_jit()`` copy of the actor (default: the runner's current actor);
    ``name`` the weights file (``policy.pt`` is what :class:`~r2r_toolkit.controllers.ppo_policy.PPOPolicyController` loads);
    its metadata goes beside it as ``<stem>.json`` (``policy.json`` for ``policy.pt``), with
    ``extra`` added.
    """
    run_dir = Path(run_dir)
    model = (model if model is not None else runner.alg.get_policy().as_jit()).to("cpu").eval()
    layers, normaliser, tensors = plain_actor_data(model)
    buf = io.BytesIO()
    torch.save(tensors, buf)
    atomic_write_bytes(run_dir / name, buf.getvalue())
    meta = {"view": env.view, "n_sections": env.n,
            "obs_dim": int(env.get_observations()["policy"].shape[-1]),
            "format": POLICY_FORMAT, "layers": layers, "normaliser": normaliser,
            "source": "rsl_rl PPO", **(extra or {})}
    meta_name = POLICY_META if name == POLICY_FILE else Path(name).with_suffix(".json").name
    atomic_write_bytes(run_dir / meta_name, json.dumps(meta, indent=2).encode())
    return run_dir / name


# ------------------------------------------------------------------------------ scoring
def nominal_score(controller: Controller, plant: PlantParams, spec: TaskSpec, reference: Any,
                  n_episodes: int = 10, seed: int = 2024) -> float:
    """Mean episode reward of ``controller`` over ``n_episodes`` seeded episodes of a case."""
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.evaluation.rollout import rollout

    env = CentralisedR2REnv(plant=plant, task=spec, reference=reference)
    tr = rollout(env, controller, n_episodes, seed)
    return float(np.nanmean(np.nansum(tr.reward, axis=1)))


def torch_score(policy: Any, plant: PlantParams, spec: TaskSpec, reference: Any, n_episodes: int = 10,
                seed: int = 2024, view: str = "centralised") -> np.ndarray:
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


# ------------------------------------------------------------------------------ training
def _phases(cfg: Any, spec: TaskSpec) -> list:
    if "curriculum" not in cfg or cfg["curriculum"] is None:
        return []
    from r2r_toolkit.training.curriculum import curriculum_from_cfg

    cur = curriculum_from_cfg(cfg["curriculum"], spec.reward.tension_bounds)
    return [(ph.end, ph.reference) for ph in cur.phases]


def _scale_actor_output(runner: Any, gain: float) -> None:
    """Scale the actor's mean head by ``gain`` and zero its bias (initial policy ~ feed-forward).

    On this plant a constant residual of 0.01 (0.02 N m) drifts a tension by ~1 N in an
    episode, so a randomly initialised mean head (outputs ~0.1-0.5) starts far worse than
    feed-forward only; a small gain (as SB3's orthogonal init with gain 0.01) starts at it.
    """
    linear = [m for m in runner.alg.get_policy().mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    n = runner.env.num_actions
    with torch.no_grad():
        linear.weight[:n].mul_(gain)
        linear.bias[:n].zero_()


class _EvalTracker:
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


class _LinearLR:
    """With ``schedule: fixed``, move the learning rate linearly to ``lr_final`` over the run.

    Update i (0-based, ``done`` before it) uses lr0 + (lr_final - lr0) i / max(iters - 1, 1).
    Late PPO iterates on this plant swing by several reward points at a constant rate; a
    decaying rate damps that. ``lr_final=None`` leaves the rate alone.
    """

    def __init__(self, runner: Any, lr_final: Optional[float], iters: int) -> None:
        self.done = 0
        if lr_final is None:
            return
        alg, update = runner.alg, runner.alg.update
        lr0 = float(alg.learning_rate)

        def decayed_update(*args: Any, **kwargs: Any) -> Any:
            lr = lr0 + (float(lr_final) - lr0) * self.done / max(iters - 1, 1)
            alg.learning_rate = lr
            for group in alg.optimizer.param_groups:
                group["lr"] = lr
            self.done += 1
            return update(*args, **kwargs)

        alg.update = decayed_update


CONFIG_FILE = "config.yaml"


def _to_yaml(cfg: dict) -> str:
    from omegaconf import OmegaConf

    return OmegaConf.to_yaml(OmegaConf.create(cfg))


def latest_rsl_rl_checkpoint(run_dir: PathLike) -> Optional[Path]:
    """The run's newest rsl-rl checkpoint ``checkpoints/model_<iteration>.pt`` (None if none)."""
    found = []
    for p in (Path(run_dir) / "checkpoints").glob("model_*.pt"):
        try:
            found.append((int(p.stem.split("_", 1)[1]), p))
        except ValueError:
            continue
    return max(found)[1] if found else None


def resume_point(run_dir: PathLike) -> Optional[Path]:
    """What resuming a PPO run reads: its newest rsl-rl checkpoint, with the resume state in it.

    Returns
    -------
    Path or None
        ``checkpoints/model_<iteration>.pt``, or None when the run has none yet.

    Raises
    ------
    PPOConfigError
        One line: the checkpoint is outside the run, not a plain weights file, or holds no resume state.
    """
    run_dir = Path(run_dir)
    ckpt = latest_rsl_rl_checkpoint(run_dir)
    if ckpt is None:
        return None
    ckpt = inside(run_dir, str(ckpt.relative_to(run_dir)), "PPO checkpoint")
    if (load_weights_only(ckpt).get("infos") or {}).get("r2r") is None:
        raise PPOConfigError(f"resume={run_dir}: {ckpt.name} holds no resume state")
    return ckpt


def total_env_steps(algo: Any) -> int:
    """Line steps of a run: ``max_iterations * num_steps_per_env * num_envs`` (the curriculum's budget)."""
    return int(algo["max_iterations"]) * int(algo["num_steps_per_env"]) * int(algo["num_envs"])


def validate_ppo(cfg: Any) -> None:
    """Check a composed ``algo=ppo`` config before any work starts (raises a one-line error)."""
    from r2r_toolkit.config import task_from_cfg, to_plain, validate
    from r2r_toolkit.training.curriculum import require_design_line

    validate(cfg)
    require_design_line(cfg, "algo=ppo")
    algo = to_plain(cfg["algo"])
    _check_algo(algo)
    rsl_rl_train_cfg(algo, 1, "unused.csv")
    _phases(to_plain(cfg), task_from_cfg(cfg["task"]))


def train_ppo(cfg: Any, run_dir: PathLike) -> dict:
    """Train PPO on the batched line and write the run folder (see the module docstring).

    Parameters
    ----------
    cfg : DictConfig or dict
        ``plant``, ``task``, ``algo`` (``conf/algo/ppo.yaml``), optional ``curriculum``
        (``conf/curriculum/``), ``seed`` and optional ``case`` (scored at the end; default the
        nominal 30 N case).
    run_dir : str or Path

    Returns
    -------
    dict
        The summary also written to ``summary.json``.
    """
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg, to_plain
    from r2r_toolkit.controllers.base import FeedforwardController
    from r2r_toolkit.envs.factory import NOMINAL_REFERENCE
    from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv
    from r2r_toolkit.task import reference_from_dict

    cfg = to_plain(cfg)
    ckpt, extra = None, None
    if cfg.get("resume"):
        run_dir = Path(str(cfg["resume"]))
        if not (run_dir / CONFIG_FILE).is_file():
            raise PPOConfigError(f"resume={run_dir}: no {CONFIG_FILE} there (not a PPO run dir)")
        from omegaconf import OmegaConf

        cfg = to_plain(OmegaConf.load(run_dir / CONFIG_FILE))
        ckpt = latest_rsl_rl_checkpoint(run_dir)
        if ckpt is None:
            raise PPOConfigError(f"resume={run_dir}: no checkpoint in {run_dir / 'checkpoints'}")
        ckpt = inside(run_dir, str(ckpt.relative_to(run_dir)), "PPO checkpoint")
        saved = load_weights_only(ckpt)
        extra = (saved.get("infos") or {}).get("r2r")
        if extra is None:
            raise PPOConfigError(f"resume={run_dir}: {ckpt.name} holds no resume state")
        resumed_it = int(saved["iter"])
    algo = dict(cfg["algo"])
    _check_algo(algo)
    plant, spec = plant_from_cfg(cfg["plant"]), task_from_cfg(cfg["task"])
    seed = int(cfg.get("seed", 0))
    torch.set_num_threads(int(algo.get("torch_threads", cfg.get("torch_threads", 1)) or 1))
    torch.manual_seed(seed)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if ckpt is None:
        atomic_write_bytes(run_dir / CONFIG_FILE, _to_yaml(cfg).encode())
    iters, steps = int(algo["max_iterations"]), int(algo["num_steps_per_env"])
    env = R2RVecEnv(num_envs=int(algo["num_envs"]), view=algo["view"],
                    local_ratio=float(algo.get("local_ratio", 0.0)), device=str(algo["device"]),
                    dtype=getattr(torch, algo.get("dtype", "float32")), seed=seed,
                    curriculum=_phases(cfg, spec) or None, total_steps=iters * steps,
                    plant=plant, task=spec)
    train_cfg = rsl_rl_train_cfg(algo, steps * env.lines, str(run_dir / "learning_curve.csv"),
                                 keep_until=None if ckpt is None else resumed_it)
    case = cfg.get("case") or {}
    ref = reference_from_dict(case["reference"]) if case.get("reference") else NOMINAL_REFERENCE
    cseed = int(case.get("seed", 2024))
    n_eval = int(algo.get("eval_episodes", 10))
    t0 = time.perf_counter()
    out = contextlib.nullcontext() if algo.get("verbose", False) else contextlib.redirect_stdout(io.StringIO())
    with out:
        runner = _runner_class()(env, train_cfg, log_dir=str(run_dir / "checkpoints"), device=str(algo["device"]))
        _scale_actor_output(runner, float(algo["actor"].get("output_gain", 1.0)))
        lr_final = algo.get("lr_final")
        if lr_final is not None and algo["algorithm"].get("schedule", "fixed") != "fixed":
            raise PPOConfigError(f"algo.lr_final={lr_final}: needs algo.algorithm.schedule=fixed")
        lr = _LinearLR(runner, None if lr_final is None else float(lr_final), iters)
        tracker = _EvalTracker(runner, env, plant, spec, ref, n_eval, cseed, int(algo.get("eval_interval", 0)),
                               iters, t0, run_dir / "eval_curve.csv")
        runner.extra_state = lambda: {"tracker": tracker.state(), "lr_done": lr.done,
                                      "env_steps_per_line": int(env.common_step_counter),
                                      "torch_rng": torch.get_rng_state()}
        remaining = iters
        if ckpt is not None:  # weights, optimiser, normalisers and iteration, then our counters
            # rsl-rl >= 6 starts at the loaded iteration + 1 (a fresh runner holds None); 5.x at
            # the runner's counter itself (a fresh runner holds 0)
            starts_after = runner.current_learning_iteration is None
            runner.load(str(ckpt))
            if not starts_after:
                runner.current_learning_iteration = resumed_it + 1
            tracker.load_state(extra["tracker"], runner)
            lr.done = int(extra["lr_done"])
            env.common_step_counter = int(extra["env_steps_per_line"])
            torch.set_rng_state(extra["torch_rng"])
            remaining = iters - (resumed_it + 1)
            print(f"[resume] {run_dir} from iteration {resumed_it + 1} of {iters}", file=sys.stderr, flush=True)
        if remaining > 0:
            runner.learn(remaining, init_at_random_ep_len=bool(algo.get("init_at_random_ep_len", True))
                         and ckpt is None)
    wall = tracker.wall()
    keep_best = bool(algo.get("keep_best", True)) and tracker.best is not None
    export_policy(runner, env, run_dir, name="policy_last.pt")
    if keep_best:
        val, it, model = tracker.best
        export_policy(runner, env, run_dir, model, extra={"iteration": it, "validation_score": val})
    else:
        export_policy(runner, env, run_dir, extra={"iteration": iters})
    summary: dict[str, Any] = {
        "algo": "ppo", "view": env.view, "seed": seed, "num_envs": env.lines, "iterations": iters,
        "env_steps": iters * steps * env.lines, "wall_time_s": wall,
        "env_steps_per_s": iters * steps * env.lines / wall, "device": str(algo["device"]),
        "torch_threads": torch.get_num_threads(),
    }
    if n_eval > 0:
        pol = PPOPolicyController(plant, spec, run_dir)
        ff = nominal_score(FeedforwardController(plant, spec), plant, spec, ref, n_eval, cseed)
        summary["eval"] = {
            "case": case.get("name", "nominal"), "n_episodes": n_eval, "seed": cseed,
            "ppo_mean_episode_reward": nominal_score(pol, plant, spec, ref, n_eval, cseed),
            "feedforward_mean_episode_reward": ff,
        }
        if tracker.rows:
            summary["eval"]["first_beats_feedforward"] = tracker.first_above(ff)
            if tracker.best is not None:  # the row of the kept (best-validation) iterate
                summary["eval"]["kept"] = next(r for r in tracker.rows if r["iteration"] == tracker.best[1])
    summary["config"] = cfg
    atomic_write_bytes(run_dir / "summary.json", json.dumps(summary, indent=2, default=str).encode())
    return summary


def main(argv: Optional[list] = None) -> int:
    """``python -m r2r_toolkit.training.ppo [overrides]``: compose plant/task/algo/curriculum and train."""
    from r2r_toolkit.config import ConfigError, compose, validate

    args = list(sys.argv[1:] if argv is None else argv)
    run_dir = next((a.split("=", 1)[1] for a in args if a.startswith("run_dir=")), None)
    args = [a for a in args if not a.startswith("run_dir=")]
    groups = {"plant": "three_section", "task": "paper", "algo": "ppo", "curriculum": "three_phase"}
    overrides, chosen = [], set()
    for a in args:  # no primary config: group choices and the new key `seed` take a '+'
        key = a.split("=", 1)[0].lstrip("+")
        if key in groups or key == "seed":
            overrides.append("+" + a.lstrip("+"))
            chosen.add(key)
        else:
            overrides.append(a)
    base = [f"+{g}={d}" for g, d in groups.items() if g not in chosen]
    base += [] if "seed" in chosen else ["+seed=0"]
    try:
        cfg = compose(None, base + overrides)  # type: ignore[arg-type]
        validate(cfg)
        run_dir = run_dir or f"runs/ppo/{cfg.algo.view}_s{cfg.get('seed', 0)}_{time.strftime('%Y%m%d_%H%M%S')}"
        summary = train_ppo(cfg, run_dir)
    except (ConfigError, PPOConfigError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({k: v for k, v in summary.items() if k != "config"}, indent=2))
    print(f"run folder: {run_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
