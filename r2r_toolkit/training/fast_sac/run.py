"""``algo=fast_sac``: build the lockstep runs (seeds x curricula) from a ``train`` config and train."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Optional

from r2r_toolkit.training.fast_sac import kernels
from r2r_toolkit.training.fast_sac.sac import ENGINES, SACHyper
from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

HYPER_KEYS = ("learning_rate", "gamma", "tau", "target_entropy", "activation", "hidden_gain", "actor_out_gain",
              "critic_out_gain", "bf16", "optimizer_impl", "engine", "elu_kernel", "amx")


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
        ("algo.elu_kernel", a.get("elu_kernel", "auto"), a.get("elu_kernel", "auto") in kernels.CHOICES,
         " or ".join(kernels.CHOICES)),
        ("algo.amx", a.get("amx", "auto"), a.get("amx", "auto") in kernels.AMX_CHOICES,
         " or ".join(kernels.AMX_CHOICES)),
        ("algo.net_arch", list(a.net_arch), len(a.net_arch) > 0 and all(int(h) >= 1 for h in a.net_arch),
         "one or more positive widths"),
    ]
    for name, value, ok, allowed in checks:
        if not ok:
            raise ConfigError(f"{name}={value}: must be {allowed}")
    known = set(group_options("curriculum"))
    for n in a.get("curricula") or []:
        if n not in known:
            raise ConfigError(f"algo.curricula: unknown curriculum {n!r}; allowed: {', '.join(sorted(known))}")
    try:
        runs_from_cfg(cfg)
    except CurriculumError as err:
        raise ConfigError(str(err)) from None


def runs_from_cfg(cfg: Any) -> list[RunSpec]:
    """Seeds ``algo.seeds`` (default ``[seed]``) crossed with curricula ``algo.curricula``."""
    from r2r_toolkit.config import compose, task_from_cfg
    from r2r_toolkit.training.curriculum import curriculum_from_cfg

    bounds = task_from_cfg(cfg.task).reward.tension_bounds
    a = cfg.algo
    seeds = [int(s) for s in (a.get("seeds") or [cfg.seed])]
    names = list(a.get("curricula") or [])
    curricula = ([curriculum_from_cfg(compose("train", [f"curriculum={n}"]).curriculum, bounds) for n in names]
                 if names else [curriculum_from_cfg(cfg.curriculum, bounds)])
    return [RunSpec(s, c) for c in curricula for s in seeds]


def trainer_from_cfg(cfg: Any, out_dir: Optional[Path]) -> FastSACTrainer:
    """A :class:`FastSACTrainer` for a composed ``train`` config with ``algo=fast_sac``."""
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg

    a = cfg.algo
    plant, spec = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    sched = Schedule(total_timesteps=int(a.total_timesteps), learning_starts=int(a.learning_starts),
                     batch_size=int(a.batch_size), buffer_size=int(a.buffer_size), eval_freq=int(cfg.eval.freq),
                     n_eval_episodes=int(cfg.eval.n_episodes), eval_seed=int(cfg.eval.seed),
                     checkpoint_freq=int(cfg.checkpoint.freq), keep=int(cfg.checkpoint.keep))
    fields = {f.name for f in dataclasses.fields(SACHyper)}
    kw = {k: a[k] for k in HYPER_KEYS if k in a and k in fields}
    return FastSACTrainer(runs_from_cfg(cfg), plant, spec, schedule=sched, out_dir=out_dir,
                          verbose=int(cfg.get("verbose", 1)), net_arch=tuple(int(h) for h in a.net_arch), **kw)


def train_fast_sac(cfg: Any, run_dir: Optional[str] = None) -> dict:
    """Train (or, given ``resume=<run dir>``, continue) the lockstep runs; return the summary."""
    import json

    import torch
    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_text

    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    if cfg.get("resume"):
        out = Path(str(cfg.resume))
        cfg = OmegaConf.merge(OmegaConf.load(out / "config.yaml"), {"resume": str(out)})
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
    return summary
