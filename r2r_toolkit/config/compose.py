"""Find the Hydra config folder (source checkout or installed wheel) and compose from it."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path
from typing import Any, Optional, Sequence

from omegaconf import DictConfig

from r2r_toolkit.errors import ConfigError

#: what an OmegaConf type-conversion message means, as "what is allowed"
EXPECTED = (("to Integer", "must be an integer"), ("to Float", "must be a number"),
            ("not a valid bool", "must be true or false"), ("to string", "must be a string"),
            ("ListConfig, list or tuple", "must be a list"), ("is not Optional", "must not be null"))


def config_dir() -> Path:
    """Absolute path of the ``conf/`` folder (installed as the ``r2r_conf`` package)."""
    return Path(str(resources.files("r2r_conf"))).resolve()


def group_options(group: str) -> list[str]:
    """Names of the configs of a group (``conf/<group>/*.yaml``), sorted."""
    folder = config_dir() / group
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def compose(config_name: str, overrides: Optional[Sequence[str]] = None,
            return_hydra_config: bool = False) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with overrides through Hydra's compose API.

    For programmatic use and tests; the CLI runs commands through ``@hydra.main`` so that
    multirun and launchers work. ``return_hydra_config`` keeps the ``hydra`` node (its
    ``runtime.choices`` name the chosen group options).

    Raises
    ------
    ConfigError
        The overrides do not compose (unknown choice or key, a value of the wrong type): one
        line from :func:`composition_message`.
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            return hydra_compose(config_name=config_name, overrides=list(overrides or []),
                                 return_hydra_config=return_hydra_config)
    except Exception as err:  # Hydra's and OmegaConf's errors are multi-line and name no allowed value
        raise ConfigError(composition_message(err)) from err


def _omegaconf_cause(err: BaseException) -> Optional[BaseException]:
    """The OmegaConf error under a Hydra composition error (it names the key), if any."""
    from omegaconf.errors import OmegaConfBaseException

    seen = 0
    while err is not None and seen < 8:
        if isinstance(err, OmegaConfBaseException):
            return err
        err, seen = err.__cause__ or err.__context__, seen + 1
    return None


def _first_line(text: str) -> str:
    lines = [line for line in str(text).strip().splitlines() if line.strip()]
    return lines[0].strip() if lines else ""


def _missing_config(err: Any) -> str:
    """``group=choice: ...`` for a config file Hydra did not find (an unknown choice or plugin)."""
    missing = str(err.missing_cfg_file)
    group, _, choice = missing.rpartition("/")
    options = [o for o in (err.options or []) if not o.startswith("base_")]
    if options:
        return f"{group}={choice}: unknown choice; valid: {', '.join(options)}"
    parent = re.match(r"In '([^']+)'", str(err))
    if parent and "/" in parent.group(1):  # a config of ours whose defaults name a missing one
        p_group, _, p_choice = parent.group(1).rpartition("/")
        return (f"{p_group}={p_choice}: needs the config {missing}, which is not installed "
                f"(a Hydra plugin: see conf/{parent.group(1)}.yaml)")
    valid = group_options(group)
    return f"{group}={choice}: unknown choice" + (f"; valid: {', '.join(valid)}" if valid else "")


def _validation(cause: Any, key: str) -> str:
    """``field=value: must be ...`` for a value of the wrong type (an OmegaConf ValidationError)."""
    full_key = str(getattr(cause, "full_key", "") or key)
    msg = _first_line(getattr(cause, "msg", None) or str(cause))
    allowed = next((text for pattern, text in EXPECTED if pattern in msg), None)
    if allowed is None:
        found = re.search(r"is not a subclass of (\w+)", msg)
        allowed = f"must be a {found.group(1)} mapping" if found else msg
    where = "" if not key or full_key.startswith(key) else f"{key}: "
    value = getattr(cause, "value", None)
    return f"{where}{full_key}={'null' if value is None else repr(value)}: {allowed}{_its_default(cause)}"


def _its_default(cause: Any) -> str:
    """`` (its default is <value>)``: the composed value the override would have replaced, where
    that is one plain value (the schema's default, or the group file's)."""
    from omegaconf import ValueNode

    node = getattr(cause, "child_node", None)
    if not isinstance(node, ValueNode) or node._is_missing() or node._is_interpolation():
        return ""
    value = node._value()
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None or isinstance(value, (int, float, str)):
        text = "null" if value is None else repr(value)
    else:
        return ""
    return f" (its default is {text})"


def _unknown_key(cause: Any) -> str:
    """``field: unknown key; keys there: ...`` for an override of a key the config lacks."""
    full_key = str(getattr(cause, "full_key", "") or getattr(cause, "key", ""))
    parent = getattr(cause, "parent_node", None)
    keys = [str(k) for k in parent.keys() if k != "hydra"] if parent is not None and hasattr(parent, "keys") else []
    there = f"; keys there: {', '.join(keys)}" if keys else ""
    return f"{full_key}: unknown key{there} (+{full_key}=VALUE adds a new one)"


def composition_message(err: BaseException) -> str:
    """One line naming the override, its value and what is allowed, for a failed composition.

    Parameters
    ----------
    err : BaseException
        What Hydra's compose raised (a missing config, a wrong type, an unknown key, a parse error).

    Returns
    -------
    str
        e.g. ``plant.dt='abc': must be a number`` or ``hydra/launcher=nope: unknown choice; valid: ...``.
    """
    from hydra.errors import MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, ValidationError

    if isinstance(err, MissingConfigException) and getattr(err, "missing_cfg_file", None):
        return _missing_config(err)
    if isinstance(err, OverrideParseException):
        return f"bad override: {_first_line(err)}"
    merging = re.match(r"Error merging override ([^=]+)=", str(err))
    key = merging.group(1).lstrip("+~") if merging else ""
    cause = _omegaconf_cause(err)
    if isinstance(cause, ValidationError):
        return _validation(cause, key)
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)):
        return _unknown_key(cause)
    return _first_line(err) or type(err).__name__
