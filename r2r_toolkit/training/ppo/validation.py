"""``algo=ppo`` options: checked before any work, and turned into the dict rsl-rl's runner takes."""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

from r2r_toolkit.config.algos import PPOAlgorithmOptions
from r2r_toolkit.controllers.ppo_policy import PPOConfigError
from r2r_toolkit.training.curriculum import curriculum_phases  # noqa: F401  (its home; PPO's modules import it here)
from r2r_toolkit.training.ppo.logger import CSV_LOGGER

#: ``algo.algorithm`` keys passed to ``rsl_rl.algorithms.PPO``: the options' fields, and rsl-rl
#: arguments a run may add (``+algo.algorithm.<key>=...``) without a default of ours
ALGO_KEYS = tuple(f.name for f in dataclasses.fields(PPOAlgorithmOptions)) + ("normalize_advantage_per_mini_batch",)
VIEWS = ("centralised", "per_roller")
DTYPES = ("float32", "float64")


def rsl_rl_train_cfg(algo: dict, steps_per_iteration: int, csv_path: str, keep_until: Optional[int] = None) -> dict:
    """The plain dict rsl-rl expects (``OnPolicyRunner(env, train_cfg)``) from a plain ``algo`` node.

    Raises
    ------
    PPOConfigError
        An ``algo.algorithm`` key rsl-rl's PPO does not take, or an actor std option out of range.
    """
    alg = {"class_name": "PPO", **{k: algo["algorithm"][k] for k in ALGO_KEYS if k in algo["algorithm"]}}
    unknown = sorted(set(algo["algorithm"]) - set(ALGO_KEYS))
    if unknown:
        raise PPOConfigError(f"algo.algorithm.{unknown[0]}: unknown option; allowed: {', '.join(ALGO_KEYS)}")
    a = algo["actor"]
    init_std, learn_std, min_std = float(a["init_std"]), a["learn_std"], a["min_std"]
    if init_std <= 0:
        raise PPOConfigError(f"algo.actor.init_std={init_std}: must be > 0")
    if not isinstance(learn_std, bool):
        raise PPOConfigError(f"algo.actor.learn_std={learn_std!r}: must be true or false")
    if min_std is not None and not 0 < float(min_std) <= init_std:
        raise PPOConfigError(f"algo.actor.min_std={min_std}: must be null or in (0, init_std={init_std}]")
    actor = _mlp(a)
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
        "critic": _mlp(algo["critic"]),
        "logger": {"class_name": CSV_LOGGER, "csv_path": csv_path, "steps_per_iteration": steps_per_iteration,
                   **({} if keep_until is None else {"keep_until": int(keep_until)})},
        "check_for_nan": True,
    }


def _mlp(net: dict) -> dict:
    """rsl-rl's ``MLPModel`` config of an ``algo.actor`` / ``algo.critic`` node."""
    return {"class_name": "MLPModel", "hidden_dims": list(net["hidden_dims"]), "activation": net["activation"],
            "obs_normalization": bool(net["obs_normalization"])}


def check_algo(algo: dict) -> None:
    """Counts, choices and the device of a plain ``algo`` node (one-line PPOConfigError)."""
    import torch

    checks = [
        ("num_envs", int(algo["num_envs"]) >= 1, "must be >= 1"),
        ("num_steps_per_env", int(algo["num_steps_per_env"]) >= 1, "must be >= 1"),
        ("max_iterations", int(algo["max_iterations"]) >= 1, "must be >= 1"),
        ("save_interval", int(algo["save_interval"]) >= 1, "must be >= 1"),
        ("torch_threads", int(algo["torch_threads"]) >= 1, "must be >= 1"),
        ("view", algo["view"] in VIEWS, f"must be {' or '.join(VIEWS)}"),
        ("dtype", algo["dtype"] in DTYPES, f"must be {' or '.join(DTYPES)}"),
        ("local_ratio", 0.0 <= float(algo["local_ratio"]) <= 1.0, "must be in [0, 1]"),
    ]
    for name, ok, allowed in checks:
        if not ok:
            raise PPOConfigError(f"algo.{name}={algo[name]!r}: {allowed}")
    lr_final = algo["lr_final"]
    if lr_final is not None and algo["algorithm"]["schedule"] != "fixed":
        raise PPOConfigError(f"algo.lr_final={lr_final}: needs algo.algorithm.schedule=fixed")
    dev = str(algo["device"])
    if dev.startswith("cuda") and not torch.cuda.is_available():
        raise PPOConfigError(f"algo.device={dev!r}: CUDA is not available here; use device=cpu")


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
    check_algo(algo)
    rsl_rl_train_cfg(algo, 1, "unused.csv")
    curriculum_phases(to_plain(cfg), task_from_cfg(cfg["task"]))
