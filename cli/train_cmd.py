"""``r2r train`` and ``r2r export``: training runs of any learner (conf/algo/) with curricula; policy export."""

from __future__ import annotations

from typing import Any, Sequence

from r2r_toolkit.config import ConfigError


def prepare_train_overrides(overrides: Sequence[str], multirun: bool) -> list[str]:
    """Check a ``train`` command line before Hydra starts; return the overrides to run.

    A single run is composed and its curriculum and algorithm options validated (a bad one ends
    the command with one line and exit code 2). ``resume=<run dir>`` writes into that run dir.
    """
    from r2r_cli.hydra_app import fail


    overrides = list(overrides)
    resume = next((o.split("=", 1)[1] for o in overrides if o.startswith("resume=")), None)
    if resume and not multirun:
        from pathlib import Path

        if not (Path(resume) / "config.yaml").is_file():
            fail(f"resume={resume}: not a training run dir (no config.yaml)")
        extra = [o for o in overrides if not o.startswith(("resume=", "hydra.", "-", "progress_bar=", "verbose="))]
        if extra:
            fail(f"resume={resume}: {extra[0]} not applied: a resumed run continues with its saved config.yaml "
                 "to its own algo.total_timesteps (start a new run to change it)")
        try:
            check_resume_dir(Path(resume))
        except ConfigError as err:
            fail(str(err))
        if not any(o.startswith("hydra.run.dir=") for o in overrides):
            overrides += [f"hydra.run.dir={resume}", "hydra.output_subdir=.hydra_resume"]
        return overrides
    return overrides  # a new run is composed and validated once, by run_hydra (cli/checks.py: check_train)


DEVICE_PATTERN = r"cpu|cuda(:\d+)?|mps|auto"


def _positive_number(text: str) -> bool:
    import math

    try:
        x = float(text)
    except (TypeError, ValueError):
        return False
    return math.isfinite(x) and x > 0


def common_train_checks(cfg: Any) -> None:
    """Options every learner shares: entropy coefficient, device, the final scoring's cases."""
    import re

    from r2r_toolkit.config import group_options
    from r2r_toolkit.config.build import check_int

    a = cfg.algo
    if "ent_coef" in a:
        ent = a.ent_coef
        text = str(ent)
        ok = (text == "auto" or (text.startswith("auto_") and _positive_number(text[5:]))
              or (not isinstance(ent, bool) and _positive_number(text)))
        if not ok:
            raise ConfigError(f"algo.ent_coef={ent!r}: must be 'auto', 'auto_<initial value > 0>' or a number > 0")
    if "device" in a and re.fullmatch(DEVICE_PATTERN, str(a.device)) is None:
        raise ConfigError(f"algo.device={a.device!r}: must be cpu, cuda, cuda:<index>, mps or auto")
    from r2r_cli.checks import check_train_options

    check_train_options(cfg)  # counts, switches, a CUDA device only where there is one, algo.seeds / curricula
    fe = cfg.get("final_eval")
    if fe is not None:
        if not isinstance(fe.get("enabled", True), bool):
            raise ConfigError(f"final_eval.enabled={fe.enabled!r}: must be true or false")
        cases = fe.get("cases") or []
        if isinstance(cases, str):
            raise ConfigError(f"final_eval.cases={cases!r}: must be a list of case names")
        valid = group_options("case")
        for c in cases:
            if str(c) not in valid:
                raise ConfigError(f"final_eval.cases: {c!r} is not a case; valid: {', '.join(valid)}")
        if fe.get("n_episodes") is not None:
            check_int("final_eval.n_episodes", fe.n_episodes, 1)
        models = fe.get("models") or []
        if isinstance(models, str) or not models or any(str(m) not in ("best", "last") for m in models) \
                or len(set(map(str, models))) != len(models):
            raise ConfigError(f"final_eval.models={list(models) if not isinstance(models, str) else models!r}: "
                              "must be a non-empty list of best and/or last, each once")
        from r2r_toolkit.controllers.factory import controller_options

        known = controller_options()
        bases = fe.get("baselines") or []
        if isinstance(bases, str):
            raise ConfigError(f"final_eval.baselines={bases!r}: must be a list of controller names")
        for b in bases:
            if str(b) not in known or str(b) in ("sac", "sac_last", "marl", "marl_last"):
                raise ConfigError(f"final_eval.baselines: {b!r} is not a baseline controller; valid: "
                                  f"{', '.join(c for c in known if c not in ('sac', 'numpy_policy', 'ppo', 'zoo', 'marl'))}")


def validate_any_train(cfg: Any) -> None:
    """Validate a composed ``train`` (or ``ablate``) config for its learner (one-line ConfigError)."""
    from r2r_toolkit.config import validate
    from r2r_toolkit.training.learners import learner_for

    validate(cfg)
    common_train_checks(cfg)
    learner_for(cfg.algo).validate(cfg)


def check_resume_dir(run_dir: Any) -> None:
    """Read what a resume will read (config.yaml, then its learner's checkpoint) and refuse a broken one."""
    from pathlib import Path

    from omegaconf import OmegaConf

    from r2r_toolkit.training.learners import learner_for

    run_dir = Path(run_dir)
    try:
        saved = OmegaConf.load(run_dir / "config.yaml")
    except Exception as err:
        raise ConfigError(f"resume={run_dir}: config.yaml unreadable ({str(err).splitlines()[0]})") from None
    if not OmegaConf.is_dict(saved) or "algo" not in saved:
        raise ConfigError(f"resume={run_dir}: config.yaml is not a training config (no algo)")
    if learner_for(saved.algo).resume_point(run_dir) is None:
        raise ConfigError(f"resume={run_dir}: no complete checkpoint in {run_dir / 'checkpoints'} "
                          "(start a new run instead)")


def _learner(cfg: Any):
    """The learner of the run: the saved run's own with ``resume=<run dir>``, else the composed one."""
    from r2r_toolkit.training.learners import learner_for

    if cfg.get("resume"):
        from pathlib import Path

        from omegaconf import OmegaConf

        return learner_for(OmegaConf.load(Path(str(cfg.resume)) / "config.yaml").algo)
    return learner_for(cfg.algo)


def run_train(cfg: Any) -> dict:
    """The ``@hydra.main`` task of ``r2r train``: the learner ``algo._target_`` names."""
    return _learner(cfg).train(cfg)


def run_export(cfg: Any) -> dict:
    """The ``@hydra.main`` task of ``r2r export``."""
    from r2r_toolkit.config import ConfigError
    from r2r_toolkit.training.export import export_policy

    if not isinstance(cfg.onnx, bool):
        raise ConfigError(f"onnx={cfg.onnx!r}: must be true or false")
    from r2r_toolkit.training.marl.export import export_marl_policy, is_marl_checkpoint

    if is_marl_checkpoint(cfg.checkpoint):  # a multi-agent run: its per-roller policy
        return export_marl_policy(cfg.checkpoint, out_dir=cfg.out_dir, onnx=cfg.onnx, n_verify=cfg.n_verify,
                                  atol=cfg.atol, seed=cfg.seed, model=str(cfg.get("model", "best")))
    return export_policy(cfg.checkpoint, out_dir=cfg.out_dir, onnx=cfg.onnx, n_verify=cfg.n_verify,
                         atol=cfg.atol, seed=cfg.seed)
