"""Find the Hydra config folder (source checkout or installed wheel) and compose from it."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Optional, Sequence

from omegaconf import DictConfig


def config_dir() -> Path:
    """Absolute path of the ``conf/`` folder (installed as the ``r2r_conf`` package)."""
    return Path(str(resources.files("r2r_conf"))).resolve()


def group_options(group: str) -> list[str]:
    """Names of the configs of a group (``conf/<group>/*.yaml``), sorted."""
    folder = config_dir() / group
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def compose(config_name: str, overrides: Optional[Sequence[str]] = None) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with overrides through Hydra's compose API.

    For programmatic use and tests; the CLI runs commands through ``@hydra.main`` so that
    multirun and launchers work.
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))
