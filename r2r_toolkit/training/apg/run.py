"""``algo=apg`` for ``r2r train``: options, training and resuming (the :class:`Learner` is :data:`APG`)."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from typing import Any, Optional

import numpy as np

from r2r_toolkit.config.build import finite_number as _finite
from r2r_toolkit.config.build import int_at_least as _int_at_least
from r2r_toolkit.config.build import positive_number as _positive
from r2r_toolkit.training.learners import Learner


def validate(cfg: Any) -> None:
    """Check an ``algo=apg`` train config; raise a one-line ``ConfigError`` naming the field."""
    from r2r_toolkit.config import ConfigError
    from r2r_toolkit.training.apg.trainer import OBJECTIVES, SELECT_ON
    from r2r_toolkit.training.curriculum import CurriculumError, curriculum_from_cfg

    a = cfg.algo
    gc = a.grad_clip
    # options added after the first runs: a saved config.yaml without them means their old behaviour
    polyak, decay, linear = a.get("polyak", 0.0), a.get("grad_decay", 1.0), a.get("linear_path", False)
    units = a.get("linear_units") or {}
    sgc = a.get("state_grad_clip")
    backtracking = a.get("backtracking", 0)
    abs_w, abs_db = a.get("tension_abs_weight", 0.0), a.get("tension_abs_deadband", 0.1)
    abs_sw = a.get("tension_abs_step_weight", 1.0)
    vel_scale = a.get("velocity_weight_scale", 1.0)
    select_on = a.get("select_on", "return")
    offset = a.get("log_cost_offset", 1e-3)
    offset_final = a.get("log_cost_offset_final")
    checks = [
        ("algo.total_timesteps", a.total_timesteps, _int_at_least(a.total_timesteps, 1), "an integer >= 1"),
        ("algo.num_envs", a.num_envs, _int_at_least(a.num_envs, 1), "an integer >= 1"),
        ("algo.learning_rate", a.learning_rate, _positive(a.learning_rate), "a positive number"),
        ("algo.final_learning_rate", a.final_learning_rate, _positive(a.final_learning_rate), "a positive number"),
        ("algo.objective", a.objective, a.objective in OBJECTIVES, " or ".join(OBJECTIVES)),
        ("algo.log_cost_offset", offset, _positive(offset), "a positive number (the c of log(R_max - R + c))"),
        ("algo.log_cost_offset_final", offset_final, offset_final is None or _positive(offset_final),
         "null (c constant) or a positive number (c at the last iteration)"),
        ("algo.select_on", select_on, select_on in SELECT_ON, " or ".join(SELECT_ON)),
        ("algo.grad_clip", gc, _finite(gc) and float(gc) >= 0, "a number >= 0 (0: no clip)"),
        ("algo.net_arch", list(a.net_arch), len(a.net_arch) > 0 and all(_int_at_least(h, 1) for h in a.net_arch),
         "one or more positive widths"),
        ("algo.out_scale", a.out_scale, a.out_scale == 0 or _positive(a.out_scale), "a number >= 0"),
        ("algo.polyak", polyak, _finite(polyak) and 0 <= float(polyak) < 1, "a number in [0, 1) (0: the iterate itself)"),
        ("algo.grad_decay", decay, _finite(decay) and 0 < float(decay) <= 1, "a number in (0, 1] (1: the exact gradient)"),
        ("algo.bptt_window", a.bptt_window, a.bptt_window is None or _int_at_least(a.bptt_window, 1),
         "null or an integer >= 1 [steps]"),
        ("algo.linear_path", linear, isinstance(linear, bool), "true or false"),
        ("algo.state_grad_clip", sgc, sgc is None or _positive(sgc), "null (never) or a positive number"),
        ("algo.backtracking", backtracking, _int_at_least(backtracking, 0), "an integer >= 0 (0: off) [halvings]"),
        ("algo.tension_abs_weight", abs_w, _finite(abs_w) and float(abs_w) >= 0, "a number >= 0 [N] (0: the reward alone)"),
        ("algo.tension_abs_deadband", abs_db, _finite(abs_db) and float(abs_db) >= 0, "a number >= 0 [N]"),
        ("algo.tension_abs_step_weight", abs_sw, _positive(abs_sw), "a positive number (1: every section alike)"),
        ("algo.velocity_weight_scale", vel_scale, _positive(vel_scale), "a positive number (1: the reward's own velocity weight)"),
        ("algo.out_gain", a.out_gain, _positive(a.out_gain) and a.out_gain >= 1, "a number >= 1"),
        ("algo.eval_every", a.eval_every, _int_at_least(a.eval_every, 1), "an integer >= 1 [iterations]"),
        ("algo.selection_episodes", a.selection_episodes, _int_at_least(a.selection_episodes, 2), "an integer >= 2"),
        ("algo.checkpoint_every", a.checkpoint_every, _int_at_least(a.checkpoint_every, 1),
         "an integer >= 1 [iterations]"),
    ]
    for key in ("tension_error", "velocity_error"):
        v = (a.obs_transform or {}).get(key)
        checks.append((f"algo.obs_transform.{key}", v, v is None or _positive(v), "null or a positive number [its unit]"))
        u = units.get(key)
        checks.append((f"algo.linear_units.{key}", u, u is None or _positive(u),
                       "null (the networks' unit) or a positive number [its unit]"))
    for name, value, ok, allowed in checks:
        if not ok:
            raise ConfigError(f"{name}={value}: must be {allowed}")
    from r2r_toolkit.controllers.obs_transform import OBS_BLOCKS

    keep = (a.obs_transform or {}).get("keep")
    keep = None if keep is None else [str(k) for k in keep]
    if keep is not None and not (keep and set(keep) <= set(OBS_BLOCKS)):
        raise ConfigError(f"algo.obs_transform.keep={keep}: must be null or one or more of {', '.join(OBS_BLOCKS)}")
    _check_init_actor(cfg)
    try:
        from r2r_toolkit.config.build import task_from_cfg

        curriculum_from_cfg(cfg.curriculum, task_from_cfg(cfg.task).reward.tension_bounds)
    except CurriculumError as err:
        raise ConfigError(str(err)) from None


def _check_init_actor(cfg: Any) -> None:
    """``algo.init_actor``: null, or an actor .npz that fits the run's actor (one-line ``ConfigError``)."""
    from r2r_toolkit.config import ConfigError

    path = cfg.algo.get("init_actor")
    if path is None:
        return
    p = Path(str(path))
    if not p.is_file():
        raise ConfigError(f"algo.init_actor={path}: must be null or an actor .npz file (no such file)")
    import torch

    from r2r_toolkit.training.apg.trainer import APGTrainer

    try:
        with np.load(p) as data:
            weights = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ConfigError(f"algo.init_actor={path}: must be an actor .npz file ({err})") from None
    from r2r_toolkit.config.build import plant_from_cfg, task_from_cfg

    with torch.no_grad():
        actor = APGTrainer.build_actor(settings_from_cfg(cfg), plant_from_cfg(cfg.plant).n_sections,
                                       task_from_cfg(cfg.task))
        try:
            actor.load_numpy_weights(weights)
        except (KeyError, ValueError) as err:
            raise ConfigError(f"algo.init_actor={path}: does not fit this run's actor: {err}") from None


def iterations(algo: Any, max_steps: int) -> int:
    """Gradient steps of a run: ``total_timesteps`` env steps in whole iterations (at least one)."""
    return max(1, math.ceil(int(algo.total_timesteps) / (int(algo.num_envs) * int(max_steps))))


def _unit(v: Any) -> Optional[float]:
    return None if v is None else float(v)


def settings_from_cfg(cfg: Any):
    """The run's :class:`~r2r_toolkit.training.apg.trainer.APGSettings`."""
    from r2r_toolkit.config.build import task_from_cfg
    from r2r_toolkit.training.apg.trainer import APGSettings

    a, spec = cfg.algo, task_from_cfg(cfg.task)
    ot = a.obs_transform or {}
    return APGSettings(
        seed=int(cfg.seed), iterations=iterations(a, spec.max_steps), num_envs=int(a.num_envs),
        learning_rate=float(a.learning_rate), final_learning_rate=float(a.final_learning_rate),
        objective=str(a.objective), log_cost_offset=float(a.get("log_cost_offset", 1e-3)),  # before it: 1e-3
        log_cost_offset_final=None if a.get("log_cost_offset_final") is None else float(a.log_cost_offset_final),
        grad_clip=float(a.grad_clip), net_arch=tuple(int(h) for h in a.net_arch),
        out_scale=float(a.out_scale), out_gain=float(a.out_gain),
        linear_path=bool(a.get("linear_path", False)),  # runs before the option: none
        linear_tension_error=_unit((a.get("linear_units") or {}).get("tension_error")),
        linear_velocity_error=_unit((a.get("linear_units") or {}).get("velocity_error")),
        tension_error=None if ot.get("tension_error") is None else float(ot["tension_error"]),
        velocity_error=None if ot.get("velocity_error") is None else float(ot["velocity_error"]),
        keep=None if ot.get("keep") is None else tuple(str(k) for k in ot["keep"]),
        bptt_window=None if a.bptt_window is None else int(a.bptt_window),
        grad_decay=float(a.get("grad_decay", 1.0)),
        state_grad_clip=_unit(a.get("state_grad_clip")),
        backtracking=int(a.get("backtracking", 0)),
        tension_abs_weight=float(a.get("tension_abs_weight", 0.0)),
        tension_abs_deadband=float(a.get("tension_abs_deadband", 0.1)),
        tension_abs_step_weight=float(a.get("tension_abs_step_weight", 1.0)),
        velocity_weight_scale=float(a.get("velocity_weight_scale", 1.0)),
        polyak=float(a.get("polyak", 0.0)),
        init_actor=None if a.get("init_actor") is None else str(a.init_actor),
        select_on=str(a.get("select_on", "return")),  # runs saved before the option selected on the return
        eval_every=int(a.eval_every), selection_episodes=int(a.selection_episodes),
        eval_seed=int(cfg.eval.seed), baselines=bool(cfg.eval.get("baselines", True)),
        checkpoint_every=int(a.checkpoint_every), keep_checkpoints=int(cfg.checkpoint.get("keep", 2)))


def trainer_from_cfg(cfg: Any, out: Optional[Path]):
    """An :class:`~r2r_toolkit.training.apg.trainer.APGTrainer` for ``cfg``, writing into ``out``."""
    from r2r_toolkit.config.build import plant_from_cfg, task_from_cfg
    from r2r_toolkit.training.apg.trainer import APGTrainer
    from r2r_toolkit.training.curriculum import curriculum_from_cfg

    spec = task_from_cfg(cfg.task)
    return APGTrainer(plant_from_cfg(cfg.plant), spec, curriculum_from_cfg(cfg.curriculum, spec.reward.tension_bounds),
                      settings_from_cfg(cfg), out, verbose=int(cfg.get("verbose", 1)),
                      progress_bar=bool(cfg.get("progress_bar", False)))


def train(cfg: Any, run_dir: Optional[str] = None) -> dict:
    """Train (or, given ``resume=<run dir>``, continue) one APG run; its summary."""
    import json

    import torch
    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_text

    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    if cfg.get("resume"):
        out = Path(str(cfg.resume))
        cfg = OmegaConf.merge(OmegaConf.load(out / "config.yaml"), {"resume": str(out)})
    else:
        out = Path(str(run_dir))
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    tr = trainer_from_cfg(cfg, out)
    if cfg.get("resume") and tr.resume():
        print(f"[resume] {out} from iteration {tr.it}", flush=True)
    summary = {"run_dir": str(out), **tr.train()}
    print(json.dumps(summary), flush=True)
    return summary


_MODEL = "r2r_toolkit.controllers.learned:resolve_checkpoint"

#: analytic policy gradients through the differentiable line (``algo=apg``); scored after training
APG = Learner("r2r_toolkit.training.apg.run:validate", "r2r_toolkit.training.apg.run:train",
              resume_fn="r2r_toolkit.training.checkpoint:state_resume_point", model_fn=_MODEL, controller="sac",
              curve_file="curve.csv", scores_in_train=False, run_dir_from_hydra=True, model_label="apg")
