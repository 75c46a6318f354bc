"""``train_ppo``: a PPO run on the batched line, start to finish (or continued from its checkpoint)."""

from __future__ import annotations

import contextlib
import io
import json
import sys
import time
from pathlib import Path
from typing import Any, Union

import torch

from r2r_toolkit.controllers.ppo_policy import PPOConfigError, PPOPolicyController
from r2r_toolkit.training.checkpoint import atomic_write_bytes
from r2r_toolkit.training.ppo.export import export_policy
from r2r_toolkit.training.ppo.runner import CHECKPOINTS, restore, resume_checkpoint, runner_class
from r2r_toolkit.training.ppo.schedule import LinearLR
from r2r_toolkit.training.ppo.scoring import EvalTracker, nominal_score
from r2r_toolkit.training.ppo.validation import check_algo, curriculum_phases, rsl_rl_train_cfg

PathLike = Union[str, Path]
CONFIG_FILE = "config.yaml"
#: options a run saved before they existed lacks, at the value it trained with where that is
#: not today's default (any other absent option takes its default, :class:`~r2r_toolkit.config.algos.PPOOptions`)
LEGACY_ABSENT = {"actor": {"learn_std": True}}  # before actor.learn_std, rsl-rl learned the std


def saved_config(run_dir: Path) -> dict:
    """A PPO run's ``config.yaml``, with the ``algo`` options it lacks filled in (see :data:`LEGACY_ABSENT`)."""
    from omegaconf import OmegaConf

    from r2r_toolkit.config import to_plain
    from r2r_toolkit.config.algos import PPOOptions
    from r2r_toolkit.config.schema import algo_defaults

    if not (run_dir / CONFIG_FILE).is_file():
        raise PPOConfigError(f"resume={run_dir}: no {CONFIG_FILE} there (not a PPO run dir)")
    saved = OmegaConf.load(run_dir / CONFIG_FILE)
    return to_plain(OmegaConf.merge({"algo": algo_defaults(PPOOptions)}, {"algo": LEGACY_ABSENT}, saved))


def default_case() -> dict:
    """The case a run scores when its config names none: ``conf/case/nominal.yaml``."""
    from r2r_toolkit.config import to_plain
    from r2r_toolkit.training.scoring import case_node

    return to_plain(case_node("nominal"))


def scale_actor_output(runner: Any, gain: float) -> None:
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


def train_ppo(cfg: Any, run_dir: PathLike) -> dict:
    """Train PPO on the batched line and write the run folder (see :mod:`r2r_toolkit.training.ppo`).

    Parameters
    ----------
    cfg : DictConfig or dict
        ``plant``, ``task``, ``algo`` (``algo=ppo``: every option, as composed), ``seed``,
        optional ``curriculum`` (``conf/curriculum/``) and optional ``case`` (scored at the end;
        default ``conf/case/nominal``). With ``resume=<run dir>`` the run's own saved config
        continues from its newest checkpoint instead.
    run_dir : str or Path

    Returns
    -------
    dict
        The summary also written to ``summary.json``.
    """
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg, to_plain
    from r2r_toolkit.controllers.base import FeedforwardController
    from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv
    from r2r_toolkit.task import reference_from_dict

    cfg = to_plain(cfg)
    ckpt, extra = None, None
    if cfg.get("resume"):
        run_dir = Path(str(cfg["resume"]))
        cfg = saved_config(run_dir)
        found = resume_checkpoint(run_dir)
        if found is None:
            raise PPOConfigError(f"resume={run_dir}: no checkpoint in {run_dir / CHECKPOINTS}")
        ckpt, saved = found
        extra, resumed_it = saved["infos"]["r2r"], int(saved["iter"])
    algo = dict(cfg["algo"])
    check_algo(algo)
    plant, spec = plant_from_cfg(cfg["plant"]), task_from_cfg(cfg["task"])
    seed = int(cfg["seed"])
    torch.set_num_threads(int(algo["torch_threads"]))
    torch.manual_seed(seed)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if ckpt is None:
        from omegaconf import OmegaConf

        atomic_write_bytes(run_dir / CONFIG_FILE, OmegaConf.to_yaml(OmegaConf.create(cfg)).encode())
    iters, steps = int(algo["max_iterations"]), int(algo["num_steps_per_env"])
    env = R2RVecEnv(num_envs=int(algo["num_envs"]), view=algo["view"], local_ratio=float(algo["local_ratio"]),
                    device=str(algo["device"]), dtype=getattr(torch, algo["dtype"]), seed=seed,
                    curriculum=curriculum_phases(cfg, spec) or None, total_steps=iters * steps,
                    plant=plant, task=spec)
    train_cfg = rsl_rl_train_cfg(algo, steps * env.lines, str(run_dir / "learning_curve.csv"),
                                 keep_until=None if ckpt is None else resumed_it)
    case = cfg.get("case") or default_case()
    ref, cseed = reference_from_dict(case["reference"]), int(case["seed"])
    n_eval = int(algo["eval_episodes"])
    t0 = time.perf_counter()
    out = contextlib.nullcontext() if algo["verbose"] else contextlib.redirect_stdout(io.StringIO())
    with out:
        runner = runner_class()(env, train_cfg, log_dir=str(run_dir / CHECKPOINTS), device=str(algo["device"]))
        scale_actor_output(runner, float(algo["actor"]["output_gain"]))
        lr_final = algo["lr_final"]
        lr = LinearLR(runner, None if lr_final is None else float(lr_final), iters)
        tracker = EvalTracker(runner, env, plant, spec, ref, n_eval, cseed, int(algo["eval_interval"]),
                              iters, t0, run_dir / "eval_curve.csv")
        runner.extra_state = lambda: {"tracker": tracker.state(), "lr_done": lr.done,
                                      "env_steps_per_line": int(env.common_step_counter),
                                      "torch_rng": torch.get_rng_state()}
        remaining = iters
        if ckpt is not None:  # weights, optimiser, normalisers and iteration, then our counters
            restore(runner, ckpt, resumed_it)
            tracker.load_state(extra["tracker"], runner)
            lr.done = int(extra["lr_done"])
            env.common_step_counter = int(extra["env_steps_per_line"])
            torch.set_rng_state(extra["torch_rng"])
            remaining = iters - (resumed_it + 1)
            print(f"[resume] {run_dir} from iteration {resumed_it + 1} of {iters}", file=sys.stderr, flush=True)
        if remaining > 0:
            runner.learn(remaining, init_at_random_ep_len=bool(algo["init_at_random_ep_len"]) and ckpt is None)
    wall = tracker.wall()
    keep_best = bool(algo["keep_best"]) and tracker.best is not None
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
            "case": case["name"], "n_episodes": n_eval, "seed": cseed,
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
