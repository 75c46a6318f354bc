"""Hydra integration: schemas, the config folder, composition and validation."""

from r2r_toolkit.config.build import (
    ConfigError,
    env_kwargs,
    plant_from_cfg,
    reference_from_cfg,
    task_from_cfg,
    to_plain,
    validate,
)
from r2r_toolkit.config.compose import compose, config_dir, group_options
from r2r_toolkit.config.schema import register

register()

__all__ = [
    "ConfigError", "compose", "config_dir", "env_kwargs", "group_options", "plant_from_cfg",
    "reference_from_cfg", "register", "task_from_cfg", "to_plain", "validate",
]
