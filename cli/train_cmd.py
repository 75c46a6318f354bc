"""``r2r train`` and ``r2r export``: SB3 SAC training runs with curricula; policy export."""

from __future__ import annotations

from typing import Any, Sequence

from r2r_toolkit.config import ConfigError


def prepare_train_overrides(overrides: Sequence[str], multirun: bool) -> list[str]:
    """Check a ``train`` command line before Hydra starts; return the overrides to run.

    A single run is composed and its curriculum and algorithm options validated (a bad one ends
    the command with one line and exit code 2). ``resume=<run dir>`` writes into that run dir.
    """
    from r2r_cli.hydra_app import fail

    from r2r_toolkit.config import compose

    overrides = list(overrides)
    resume = next((o.split("=", 1)[1] for o in overrides if o.startswith("resume=")), None)
    if resume and not multirun:
        from pathlib import Path

        if not (Path(resume) / "config.yaml").is_file():
            fail(f"resume={resume}: not a training run dir (no config.yaml)")
        if not any(o.startswith("hydra.run.dir=") for o in overrides):
            overrides += [f"hydra.run.dir={resume}", "hydra.output_subdir=.hydra_resume"]
        return overrides
    if not multirun:
        try:
            validate_any_train(compose("train", [o for o in overrides if not o.startswith(("hydra.", "-"))]))
        except ConfigError as err:
            fail(str(err))
        except Exception as err:  # composition errors (unknown key, wrong type)
            fail(str(err).strip().splitlines()[0])
    return overrides


def validate_any_train(cfg: Any) -> None:
    """Validate a composed ``train`` (or ``ablate``) config for its learner (one-line ConfigError)."""
    from r2r_toolkit.config import validate
    from r2r_toolkit.training.sac import validate_train

    validate(cfg)
    if cfg.algo.get("name") == "ppo":  # rsl-rl PPO on the batched torch line
        from r2r_toolkit.training.ppo import validate_ppo

        validate_ppo(cfg)
    elif cfg.algo.get("name") == "fast_sac":  # the batched lockstep SAC
        from r2r_toolkit.training.fast_sac.run import validate_fast_sac

        validate_fast_sac(cfg)
    else:
        validate_train(cfg)


def _algo_name(cfg: Any) -> str:
    """The algorithm of the run: the saved run's own with ``resume=<run dir>``, else the composed one."""
    if cfg.get("resume"):
        from pathlib import Path

        from omegaconf import OmegaConf

        return str(OmegaConf.load(Path(str(cfg.resume)) / "config.yaml").algo.get("name", "sac"))
    return str(cfg.algo.get("name", "sac"))


def run_train(cfg: Any) -> dict:
    """The ``@hydra.main`` task of ``r2r train`` (SB3 SAC, ``algo=fast_sac`` or ``algo=ppo``)."""
    algo = _algo_name(cfg)
    if algo == "ppo":
        from hydra.core.hydra_config import HydraConfig

        from r2r_toolkit.training.ppo import train_ppo

        return train_ppo(cfg, HydraConfig.get().runtime.output_dir)
    if algo == "fast_sac":
        from r2r_toolkit.training.fast_sac.run import train_fast_sac

        return train_fast_sac(cfg)
    from r2r_toolkit.training.sac import train

    return train(cfg)


def run_export(cfg: Any) -> dict:
    """The ``@hydra.main`` task of ``r2r export``."""
    from r2r_toolkit.config import ConfigError
    from r2r_toolkit.training.export import export_policy

    if not isinstance(cfg.onnx, bool):
        raise ConfigError(f"onnx={cfg.onnx!r}: must be true or false")
    return export_policy(cfg.checkpoint, out_dir=cfg.out_dir, onnx=cfg.onnx, n_verify=cfg.n_verify,
                         atol=cfg.atol, seed=cfg.seed)
