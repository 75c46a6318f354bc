"""SB3 SAC on the centralised env with a curriculum: the paper's training run (Sec. 2.4-2.5, 3).

:func:`train` does the whole run from a composed ``train`` config: seeds every RNG, builds the
training and evaluation envs, the model (paper networks, orthogonal init), the callbacks
(curriculum, evaluation / learning curve / best model, checkpoints, progress bar), learns to
``algo.total_timesteps`` (resuming from the run's newest checkpoint when asked), saves the last
model, scores the best model on the test cases and prints a one-line summary.
"""

from __future__ import annotations

import random
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
from omegaconf import OmegaConf

from r2r_toolkit.config import ConfigError, env_kwargs, task_from_cfg
from r2r_toolkit.training.checkpoint import (
    atomic_save_model,
    atomic_write_json,
    atomic_write_text,
    latest_checkpoint,
    load_replay_buffer,
    load_state,
)
from r2r_toolkit.training.curriculum import (
    Curriculum,
    CurriculumError,
    curriculum_from_cfg,
    describe_phase,
    make_curriculum_callback,
)


def seed_everything(seed: int) -> None:
    """Seed python's ``random``, numpy's global RNG and torch (SB3 and the envs are seeded apart)."""
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def curriculum_of(cfg: Any) -> Curriculum:
    """The validated curriculum of a ``train`` config (ConfigError on a bad one)."""
    from r2r_toolkit.config import task_from_cfg

    bounds = task_from_cfg(cfg.task).reward.tension_bounds
    try:
        return curriculum_from_cfg(cfg.curriculum, bounds)
    except CurriculumError as err:
        raise ConfigError(str(err)) from None


def sac_hyper_checks(a: Any) -> list[tuple[str, Any, bool, str]]:
    """(field, value, ok, allowed) for the SAC hyper-parameters both trainers share."""
    return [
        ("algo.total_timesteps", a.total_timesteps, a.total_timesteps >= 1, ">= 1"),
        ("algo.learning_rate", a.learning_rate, a.learning_rate > 0, "> 0"),
        ("algo.gamma", a.gamma, 0 < a.gamma <= 1, "in (0, 1]"),
        ("algo.tau", a.tau, 0 < a.tau <= 1, "in (0, 1]"),
        ("algo.batch_size", a.batch_size, a.batch_size >= 1, ">= 1"),
        ("algo.buffer_size", a.buffer_size, a.buffer_size >= a.batch_size, ">= algo.batch_size"),
        ("algo.learning_starts", a.learning_starts, a.learning_starts >= 0, ">= 0"),
    ]


def validate_train(cfg: Any) -> None:
    """Check the parts of a ``train`` config that its schemas cannot (one-line ConfigError)."""
    from r2r_toolkit.controllers.networks import ACTIVATIONS
    from r2r_toolkit.training.curriculum import require_design_line

    curriculum_of(cfg)
    require_design_line(cfg, "algo=sac (SB3)")
    a = cfg.algo
    checks = sac_hyper_checks(a) + [
        ("algo.train_freq", a.train_freq, a.train_freq >= 1, ">= 1"),
        ("algo.gradient_steps", a.gradient_steps, a.gradient_steps >= 1, ">= 1"),
        ("algo.n_envs", a.n_envs, a.n_envs >= 1, ">= 1"),
        ("algo.net_arch", list(a.net_arch), len(a.net_arch) > 0 and min(a.net_arch) >= 1,
         "one or more positive widths"),
        ("algo.activation", a.activation, a.activation in ACTIVATIONS, " | ".join(ACTIVATIONS)),
        ("eval.freq", cfg.eval.freq, cfg.eval.freq >= 1, ">= 1"),
        ("eval.n_episodes", cfg.eval.n_episodes, cfg.eval.n_episodes >= 1, ">= 1"),
        ("checkpoint.freq", cfg.checkpoint.freq, cfg.checkpoint.freq >= 1, ">= 1"),
    ]
    for name, value, ok, allowed in checks:
        if not ok:
            raise ConfigError(f"{name}={value}: must be {allowed}")
    if not (a.ent_coef == "auto" or a.ent_coef.startswith("auto_")):
        try:
            float(a.ent_coef)
        except ValueError:
            raise ConfigError(f"algo.ent_coef={a.ent_coef!r}: must be 'auto', 'auto_<init>' or a number") from None


def make_vec_env(cfg: Any, reference, n_envs: int = 1):
    """A ``DummyVecEnv`` of monitored :class:`CentralisedR2REnv` built from the plant/task config."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    kw = env_kwargs(cfg)
    return DummyVecEnv([lambda: Monitor(CentralisedR2REnv(reference=reference, **kw)) for _ in range(n_envs)])


def build_model(cfg: Any, env, seed: int, tensorboard_log: Optional[str] = None):
    """SB3 SAC with the config's hyper-parameters and (optionally) orthogonal initialisation."""
    from stable_baselines3 import SAC

    from r2r_toolkit.controllers.networks import orthogonal_init, policy_kwargs

    a = cfg.algo
    n_act = int(np.prod(env.action_space.shape))
    ent = a.ent_coef if str(a.ent_coef).startswith("auto") else float(a.ent_coef)
    model = SAC(
        "MlpPolicy", env,
        learning_rate=float(a.learning_rate), buffer_size=int(a.buffer_size),
        learning_starts=int(a.learning_starts), batch_size=int(a.batch_size), tau=float(a.tau),
        gamma=float(a.gamma), train_freq=int(a.train_freq), gradient_steps=int(a.gradient_steps),
        ent_coef=ent, target_entropy=float(a.target_entropy) if a.target_entropy is not None else -float(n_act),
        policy_kwargs=policy_kwargs(a.net_arch, a.activation), tensorboard_log=tensorboard_log,
        verbose=int(cfg.get("verbose", 0)), seed=int(seed), device=str(a.device),
    )
    if a.ortho_init:
        orthogonal_init(model.policy, float(a.hidden_gain), float(a.actor_out_gain), float(a.critic_out_gain))
    return model


def _run_dir(run_dir: Optional[str]) -> Path:
    if run_dir is not None:
        return Path(run_dir)
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return Path(HydraConfig.get().runtime.output_dir)
    raise ConfigError("run_dir: not given and no Hydra run is active")


def train(cfg: Any, run_dir: Optional[str] = None) -> dict[str, Any]:
    """Run (or resume) a training run; return its summary.

    Parameters
    ----------
    cfg : DictConfig
        A composed ``train`` config (``conf/train.yaml``).
    run_dir : str, optional
        Output folder; default: the Hydra run dir. With ``cfg.resume`` set, the run continues
        in that folder with the config saved there.

    Returns
    -------
    dict
        ``summary.json``: timesteps, best model step and reward, final scores per case.
    """
    import torch
    from stable_baselines3.common.logger import configure

    resume_state = None
    if cfg.get("resume"):
        out = Path(str(cfg.resume))
        saved = out / "config.yaml"
        if not saved.is_file():
            raise ConfigError(f"resume={cfg.resume}: no config.yaml there (not a training run dir)")
        cfg = OmegaConf.merge(OmegaConf.load(saved), {"resume": str(out)})
        ckpt = latest_checkpoint(out)
        if ckpt is None:
            raise ConfigError(f"resume={out}: no complete checkpoint in {out / 'checkpoints'}")
    else:
        out = _run_dir(run_dir)
        ckpt = None
    validate_train(cfg)
    out.mkdir(parents=True, exist_ok=True)
    if ckpt is None:
        atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))

    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    seed = int(cfg.seed)
    seed_everything(seed)
    curriculum = curriculum_of(cfg)
    total = int(cfg.algo.total_timesteps)
    first = curriculum.phases[0].reference
    env = make_vec_env(cfg, first, int(cfg.algo.n_envs))
    eval_env = make_vec_env(cfg, first, 1)
    eval_seed = seed + int(cfg.eval.seed)

    from stable_baselines3 import SAC

    from r2r_toolkit.training.callbacks import RunRecord, make_callbacks

    if ckpt is not None:
        resume_state = load_state(ckpt)
        if int(resume_state["total_timesteps"]) != total:
            raise ConfigError(f"resume={out}: checkpoint total {resume_state['total_timesteps']} != "
                              f"algo.total_timesteps={total}")
        model = SAC.load(ckpt / "model.zip", env=env, device=str(cfg.algo.device))
        load_replay_buffer(model.replay_buffer, ckpt / "replay_buffer.npz")
        record = RunRecord.from_state(resume_state["record"])
        best = out / "best_model.json"
        if best.is_file():  # a best model saved after the checkpoint stays the one to beat
            import json

            b = json.loads(best.read_text())
            if float(b["eval_mean_reward"]) > record.best_mean_reward:
                record.best_mean_reward, record.best_timesteps = float(b["eval_mean_reward"]), int(b["timesteps"])
        print(f"[resume] {out} from step {model.num_timesteps} of {total}", flush=True)
    else:
        model = build_model(cfg, env, seed)
        record = RunRecord()
    model.set_logger(configure(str(out / "tb"), ["stdout", "tensorboard"] if cfg.get("verbose", 1) else
                               ["tensorboard"]))

    cur_cb = make_curriculum_callback(curriculum, total, eval_envs=[eval_env], verbose=1)
    if resume_state is not None:
        cur_cb.switches = [tuple(s) for s in resume_state["switches"]]
    callbacks = make_callbacks(
        out, record, cur_cb, eval_env, total, int(cfg.eval.freq), int(cfg.eval.n_episodes), eval_seed,
        int(cfg.checkpoint.freq), int(cfg.checkpoint.keep), bool(cfg.get("progress_bar", True)),
        resume_state=resume_state, task_spec=task_from_cfg(cfg.task))
    remaining = total - int(model.num_timesteps)
    print(f"[train] {cfg.curriculum.name} seed {seed}: {total} steps ({remaining} to go), phases "
          + "; ".join(f"<{ph.end:g}: {describe_phase(ph)}" for ph in curriculum.phases)
          + f", run dir {out}", flush=True)
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=False,
                    log_interval=4, progress_bar=False)
    atomic_save_model(model, out / "last_model.zip")
    train_s = time.perf_counter() - t0

    scores = None
    if cfg.final_eval.enabled:
        scores = final_scores(out, cfg)
    curve_best = max(record.curve, key=lambda r: r["eval_mean_reward"]) if record.curve else None
    summary = {
        "run_dir": str(out), "curriculum": str(cfg.curriculum.name), "seed": seed,
        "timesteps": int(model.num_timesteps), "total_timesteps": total,
        "switches": [list(s) for s in cur_cb.switches],
        "best_timesteps": record.best_timesteps, "best_eval_mean_reward": record.best_mean_reward,
        "last_eval_mean_reward": record.curve[-1]["eval_mean_reward"] if record.curve else None,
        "curve_best": curve_best, "wall_time_s": record.wall_time(), "train_time_this_attempt_s": train_s,
        "final_scores": scores,
    }
    atomic_write_json(out / "summary.json", summary)
    print(summary_line(summary), flush=True)
    env.close()
    eval_env.close()
    return summary


def summary_line(s: dict[str, Any]) -> str:
    """The one line printed at the end of a run."""
    parts = [f"[done] {s['curriculum']} seed {s['seed']}: {s['timesteps']} steps in {s['wall_time_s'] / 60:.1f} min",
             f"best eval {s['best_eval_mean_reward']:.3f} @ {s['best_timesteps']}",
             f"last eval {s['last_eval_mean_reward']:.3f}" if s["last_eval_mean_reward"] is not None else ""]
    for case, res in (s.get("final_scores") or {}).items():
        if isinstance(res, dict) and "summary" in res:
            summ = res["summary"]
            txt = f"{case}:"
            for key in ("episode_reward", "tension_mae", "step_mae"):
                if key in summ:
                    txt += f" {key} {summ[key]['mean']:.4g}"
            parts.append(txt)
        elif isinstance(res, dict) and "error" in res:
            parts.append(f"{case}: not scored ({res['error']})")
    return " | ".join(p for p in parts if p) + f" | {s['run_dir']}"


def final_scores(run_dir: Path, cfg: Any) -> dict[str, Any]:
    """Score the run's models (``final_eval.models``) beside ``final_eval.baselines`` on
    ``final_eval.cases`` through the evaluation harness (:func:`~r2r_toolkit.training.scoring.final_scores`).

    Writes ``final_scores.json``; a case the harness cannot score is recorded with its error
    (the run's artefacts stay valid and ``r2r eval controller=sac checkpoint=<run dir>`` scores it).
    """
    from r2r_toolkit.training.scoring import final_scores as score_run

    results = score_run(run_dir, cfg)
    atomic_write_json(run_dir / "final_scores.json", results)
    return results
