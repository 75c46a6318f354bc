"""``algo=fast_sac``: build the lockstep runs (seeds x curricula) from a ``train`` config and train."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

from r2r_toolkit.config.build import finite_number as _finite
from r2r_toolkit.config.build import int_at_least as _int_at_least
from r2r_toolkit.config.build import positive_number as _positive
from r2r_toolkit.controllers.obs_transform import OBS_BLOCKS, ObservationTransform, reference_anchor
from r2r_toolkit.controllers.residual_base import BASES
from r2r_toolkit.training.fast_sac import kernels
from r2r_toolkit.training.fast_sac.sac import ENGINES
from r2r_toolkit.training.fast_sac.trainer import (
    REWARD_TRANSFORMS,
    WARMUPS,
    FastSACTrainer,
    LearnerAids,
    RunSpec,
    Schedule,
)

HYPER_KEYS = ("learning_rate", "actor_learning_rate", "init_log_std", "gamma", "tau", "target_entropy",
              "activation", "hidden_gain", "actor_out_gain", "critic_out_gain", "optimizer_impl", "engine",
              "elu_kernel", "amx", "actor_polyak")


LOCKSTEP_MODES = ("auto", "true", "false")


def lockstep_pays(algo: Any) -> bool:
    """Whether ``r2r ablate`` should train a fast SAC ablation's members in lockstep (one process).

    ``algo.lockstep``: ``true`` / ``false``, or ``auto``: only on a CUDA device. Measured on CPU, one
    torch thread (docs/fast_sac.md): nine runs in lockstep made 4.0-4.5x SB3's steps/s in total
    against 4.5-4.7x for one run alone (AVX-512 + AMX-BF16, bf16), and 1.58x against 2.16x (AVX-512,
    no AMX, fp32), so on a CPU one run per process is faster, and separate processes also use every
    core (``hydra/launcher=parallel``).
    """
    mode = str(algo.lockstep).lower()
    if mode != "auto":
        return mode == "true"
    return str(algo.get("device", "cpu")).startswith("cuda")


def resume_point(run_dir: Any) -> Optional[Path]:
    """What resuming a fast SAC run reads: the checkpoint ``checkpoints/latest.json`` names, loaded.

    Returns
    -------
    Path or None
        The checkpoint folder (``checkpoints/step_<t>``), or None when the run has none yet.

    Raises
    ------
    CheckpointError
        One line: ``latest.json`` or the state is malformed, or names a path outside the run.
    """
    from r2r_toolkit.training.checkpoint import state_resume_point

    return state_resume_point(run_dir)


def saved_with_defaults(saved: Any) -> Any:
    """A saved run's config with the ``algo`` options it lacks (written before they existed) at
    their defaults (:class:`~r2r_toolkit.config.algos.FastSACOptions`: off, as such a run trained)."""
    from omegaconf import OmegaConf

    from r2r_toolkit.config.algos import FastSACOptions
    from r2r_toolkit.config.schema import algo_defaults

    return OmegaConf.merge({"algo": algo_defaults(FastSACOptions)}, saved)


def validate_fast_sac(cfg: Any) -> None:
    """Check an ``algo=fast_sac`` train config; raise a one-line ``ConfigError`` naming the field."""
    from r2r_toolkit.config import ConfigError, group_options
    from r2r_toolkit.training.curriculum import CurriculumError
    from r2r_toolkit.training.sac import sac_hyper_checks

    a = cfg.algo
    checks = sac_hyper_checks(a) + [
        ("algo.activation", a.activation, a.activation in ("elu", "relu", "tanh"), "elu, relu or tanh"),
        ("algo.optimizer_impl", a.optimizer_impl, a.optimizer_impl in ("fused", "foreach", "default"),
         "fused, foreach or default"),
        ("algo.engine", a.engine, a.engine in ENGINES, " or ".join(ENGINES)),
        ("algo.elu_kernel", a.elu_kernel, a.elu_kernel in kernels.CHOICES, " or ".join(kernels.CHOICES)),
        ("algo.amx", a.amx, a.amx in kernels.AMX_CHOICES, " or ".join(kernels.AMX_CHOICES)),
        ("algo.net_arch", list(a.net_arch), len(a.net_arch) > 0 and all(int(h) >= 1 for h in a.net_arch),
         "one or more positive widths"),
        ("algo.warmup", a.warmup, a.warmup in WARMUPS, " or ".join(WARMUPS)),
        ("algo.anchor", a.anchor, str(a.anchor).lower() in ANCHORS, " or ".join(ANCHORS[:3])),
        ("algo.eval_on", a.eval_on, a.eval_on in ("phase", "final"), "phase or final"),
        ("algo.base", a.base, a.base in BASES, " or ".join(BASES)),
        ("algo.residual_scale", a.residual_scale, _positive(a.residual_scale) and float(a.residual_scale) <= 1.0
         and (a.base == "lqr" or float(a.residual_scale) == 1.0), "in (0, 1], and 1 unless algo.base=lqr"),
        ("algo.lockstep", a.lockstep, str(a.lockstep).lower() in LOCKSTEP_MODES, " or ".join(LOCKSTEP_MODES)),
        ("algo.bf16", a.bf16, a.bf16 in (True, False, "auto"), "true, false or auto"),
        ("algo.reward_transform", a.reward_transform, a.reward_transform in REWARD_TRANSFORMS,
         " or ".join(REWARD_TRANSFORMS)),
    ]
    for key in ("warmup_std", "reward_scale", "init_ent_coef"):
        checks.append((f"algo.{key}", a[key], _positive(a[key]), "a positive number"))
    ca = a.critic_arch
    checks.append(("algo.critic_arch", None if ca is None else list(ca),
                   ca is None or (len(ca) > 0 and all(_int_at_least(h, 1) for h in ca)), "null or one or more positive widths"))
    checks.append(("algo.gradient_steps", a.gradient_steps, _int_at_least(a.gradient_steps, 1), "an integer >= 1"))
    checks.append(("algo.n_step", a.n_step, _int_at_least(a.n_step, 1), "an integer >= 1"))
    ee = a.selection_episodes
    checks.append(("algo.selection_episodes", ee, ee is None or _int_at_least(ee, 1), "null or an integer >= 1"))
    ap = a.actor_polyak
    checks.append(("algo.actor_polyak", ap, ap is None or (_positive(ap) and float(ap) <= 1.0), "null or in (0, 1]"))
    alr = a.actor_learning_rate
    checks.append(("algo.actor_learning_rate", alr, alr is None or _positive(alr), "null or a positive number"))
    checks.append(("algo.init_log_std", a.init_log_std, _finite(a.init_log_std), "a finite number"))
    checks.append(("algo.actor_starts", a.actor_starts, _int_at_least(a.actor_starts, 0), "an integer >= 0"))
    for key in ("tension_error", "velocity_error"):
        v = (a.obs_transform or {}).get(key)
        checks.append((f"algo.obs_transform.{key}", v, v is None or _positive(v), "null or a positive number [its unit]"))
    keep = (a.obs_transform or {}).get("keep")
    keep = None if keep is None else [str(k) for k in keep]
    checks.append(("algo.obs_transform.keep", keep, keep is None or (bool(keep) and set(keep) <= set(OBS_BLOCKS)),
                   "null or one or more of " + ", ".join(OBS_BLOCKS)))
    for name, value, ok, allowed in checks:
        if not ok:
            raise ConfigError(f"{name}={value}: must be {allowed}")
    known = set(group_options("curriculum"))
    for n in a.curricula or []:
        if n not in known:
            raise ConfigError(f"algo.curricula: unknown curriculum {n!r}; allowed: {', '.join(sorted(known))}")
    try:
        runs_from_cfg(cfg)
    except CurriculumError as err:
        raise ConfigError(str(err)) from None


ANCHORS = ("off", "train", "deploy", "false", "true")  # false/true: off/train


def resolve_bf16(value: Any) -> bool:
    """``algo.bf16``: true | false | auto (bf16 where the CPU has AMX-BF16, fp32 elsewhere)."""
    if isinstance(value, str) and value == "auto":
        return kernels.cpu_has_amx_bf16()
    return bool(value)


def aids_from_cfg(cfg: Any) -> LearnerAids:
    """The :class:`LearnerAids` of an ``algo`` node (fast_sac's defaults: none of them, the paper's run)."""
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg

    a = cfg.algo
    ot = a.obs_transform or {}
    te, ve, keep = ot.get("tension_error"), ot.get("velocity_error"), ot.get("keep")
    tf = None
    if te is not None or ve is not None or keep is not None:
        tf = ObservationTransform.for_task(task_from_cfg(cfg.task), plant_from_cfg(cfg.plant).n_sections,
                                           None if te is None else float(te), None if ve is None else float(ve),
                                           None if keep is None else list(keep))
    base = None
    if str(a.get("base", "feedforward")) != "feedforward":
        from r2r_toolkit.controllers.residual_base import make_base

        base = make_base(str(a.base), plant_from_cfg(cfg.plant), task_from_cfg(cfg.task),
                         residual_scale=float(a.get("residual_scale", 1.0)))
    return LearnerAids(obs_transform=tf, reward_scale=float(a.reward_scale), reward_transform=str(a.reward_transform),
                       warmup=str(a.warmup), warmup_std=float(a.warmup_std), base=base)


def runs_from_cfg(cfg: Any) -> list[RunSpec]:
    """Seeds ``algo.seeds`` (default ``[seed]``) crossed with curricula ``algo.curricula``."""
    from r2r_toolkit.config import compose, task_from_cfg
    from r2r_toolkit.training.curriculum import curriculum_from_cfg

    bounds = task_from_cfg(cfg.task).reward.tension_bounds
    a = cfg.algo
    seeds = [int(s) for s in (a.seeds or [cfg.seed])]
    names = list(a.curricula or [])
    curricula = ([curriculum_from_cfg(compose("train", [f"curriculum={n}"]).curriculum, bounds) for n in names]
                 if names else [curriculum_from_cfg(cfg.curriculum, bounds)])
    return [RunSpec(s, c) for c in curricula for s in seeds]


def trainer_from_cfg(cfg: Any, out_dir: Optional[Path]) -> FastSACTrainer:
    """A :class:`FastSACTrainer` for a composed ``train`` config with ``algo=fast_sac``."""
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg

    a = cfg.algo
    plant, spec = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    sched = Schedule(total_timesteps=int(a.total_timesteps), learning_starts=int(a.learning_starts),
                     actor_starts=int(a.actor_starts), eval_on=str(a.eval_on),
                     batch_size=int(a.batch_size), buffer_size=int(a.buffer_size), eval_freq=int(cfg.eval.freq),
                     n_eval_episodes=int(a.selection_episodes or cfg.eval.n_episodes), eval_seed=int(cfg.eval.seed),
                     baselines=bool(cfg.eval.get("baselines", True)),
                     checkpoint_freq=int(cfg.checkpoint.freq), keep=int(cfg.checkpoint.keep),
                     gradient_steps=int(a.get("gradient_steps", 1)), n_step=int(a.get("n_step", 1)))
    kw = {k: a[k] for k in HYPER_KEYS}
    kw["init_log_alpha"] = math.log(float(a.init_ent_coef))
    kw["bf16"] = resolve_bf16(a.bf16)
    if a.get("critic_arch"):
        kw["critic_arch"] = tuple(int(h) for h in a.critic_arch)
    anchor = str(a.anchor).lower()
    if anchor in ("train", "deploy", "true"):
        kw["anchor"] = reference_anchor(plant.n_sections)
        kw["anchor_in_training"] = anchor != "deploy"
    return FastSACTrainer(runs_from_cfg(cfg), plant, spec, schedule=sched, out_dir=out_dir,
                          verbose=int(cfg.get("verbose", 1)), aids=aids_from_cfg(cfg),
                          net_arch=tuple(int(h) for h in a.net_arch), **kw)


def _curriculum_node(name: str) -> Any:
    from omegaconf import OmegaConf

    from r2r_toolkit.config import config_dir

    node = OmegaConf.load(config_dir() / "curriculum" / f"{name}.yaml")
    node.pop("defaults", None)
    return node


def finalize_runs(cfg: Any, out: Path) -> list[str]:
    """Give each run of a lockstep folder its own ``config.yaml`` (its seed and curriculum, so
    ``r2r report`` and ``r2r eval`` read it like any run) and, where ``final_eval.enabled`` and it
    has none yet, ``final_scores.json``: its best actor scored on ``final_eval.cases`` by the
    evaluation harness. Returns one status line per run; a run that cannot be scored gets a
    ``failed.json`` and the others go on."""
    import json
    import traceback

    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_json, atomic_write_text
    from r2r_toolkit.training.scoring import final_scores

    a = cfg.algo
    seeds = [int(s) for s in (a.seeds or [cfg.seed])]
    curricula = [str(c) for c in (a.curricula or [cfg.curriculum.name])]
    status = []
    for cur in curricula:
        for seed in seeds:
            run = out / f"{cur}_s{seed}"
            label = f"{cur} seed {seed}"
            run_cfg = OmegaConf.merge(cfg, {"seed": seed, "algo": {"seeds": [seed], "curricula": [cur]}})
            if cur != cfg.curriculum.name:
                run_cfg.curriculum = _curriculum_node(cur)
            if "ablation_variant" in run_cfg and run_cfg.get("ablation_variant") is None and len(curricula) > 1:
                run_cfg.ablation_variant = cur  # the curricula of one lockstep job are the variants
            atomic_write_text(run / "config.yaml", OmegaConf.to_yaml(run_cfg, resolve=True))
            if not bool(cfg.final_eval.get("enabled", True)):
                continue
            if (run / "final_scores.json").is_file():
                status.append(f"[skip] {label}: scored")
                continue
            try:
                scores = final_scores(run, run_cfg)
                atomic_write_json(run / "final_scores.json", scores)
                status.append(f"[done] {label}")
            except Exception as err:  # one run's failure does not sink the others
                atomic_write_text(run / "failed.json", json.dumps(
                    {"run": label, "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc()}))
                status.append(f"[failed] {label}: {type(err).__name__}: {err}")
    print("\n".join(status), flush=True)
    return status


def train_fast_sac(cfg: Any, run_dir: Optional[str] = None, finalize: bool = True) -> dict:
    """Train (or, given ``resume=<run dir>``, continue) the lockstep runs; return the summary.

    With ``finalize`` each run then gets its ``config.yaml`` and final scores (:func:`finalize_runs`).
    """
    import json

    import torch
    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_text

    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    if cfg.get("resume"):
        out = Path(str(cfg.resume))
        cfg = OmegaConf.merge(saved_with_defaults(OmegaConf.load(out / "config.yaml")), {"resume": str(out)})
    else:
        if run_dir is None:
            from hydra.core.hydra_config import HydraConfig

            run_dir = HydraConfig.get().runtime.output_dir
        out = Path(run_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    tr = trainer_from_cfg(cfg, out)
    if cfg.get("resume") and tr.resume():
        print(f"[resume] {out} from step {tr.t}", flush=True)
    runs = tr.train()
    summary = {"run_dir": str(out), "runs": runs}
    print(json.dumps(summary), flush=True)
    if finalize:
        summary["final"] = finalize_runs(cfg, out)
    return summary
