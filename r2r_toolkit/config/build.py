"""Turn composed configs into the toolkit's validated objects, with one-line errors."""

from __future__ import annotations

import math
from typing import Any

from omegaconf import DictConfig, OmegaConf

from r2r_toolkit.errors import ConfigError
from r2r_toolkit.plant import PlantConfigError, PlantParams
from r2r_toolkit.task import ReferenceConfigError, ReferenceSchedule, TaskConfigError, TaskSpec


def to_plain(node: Any) -> Any:
    """A resolved plain-Python copy of a config node (dicts and lists)."""
    if isinstance(node, (DictConfig,)) or OmegaConf.is_config(node):
        return OmegaConf.to_container(node, resolve=True)
    return node


def _per_element(value: Any) -> Any:
    return tuple(float(x) for x in value) if isinstance(value, (list, tuple)) else float(value)


def plant_from_cfg(cfg: Any) -> PlantParams:
    """:class:`PlantParams` from a ``plant`` node."""
    d = dict(to_plain(cfg))
    d.pop("name", None)
    try:
        for key in ("R", "J", "f_b", "L"):
            if key in d:
                d[key] = _per_element(d[key])
        return PlantParams(**d)
    except PlantConfigError as err:
        raise ConfigError(f"plant.{err}") from None
    except TypeError as err:
        raise ConfigError(f"plant: {err}") from None


def task_from_cfg(cfg: Any) -> TaskSpec:
    """:class:`TaskSpec` from a ``task`` node."""
    from r2r_toolkit.task import RewardSpec

    d = dict(to_plain(cfg))
    reward = dict(d.pop("reward", {}) or {})
    try:
        reward = RewardSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in reward.items()})
        return TaskSpec(reward=reward, **{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
    except TaskConfigError as err:
        raise ConfigError(f"task.{err}") from None
    except TypeError as err:
        raise ConfigError(f"task: {err}") from None


def reference_from_cfg(cfg: Any, plant: PlantParams, task: TaskSpec):
    """A validated reference (schedule or distribution) from a ``reference`` node."""
    from r2r_toolkit.task import reference_from_dict

    try:
        ref = reference_from_dict(to_plain(cfg))
        if isinstance(ref, ReferenceSchedule):
            ref.validate(plant.n_sections, task.reward.tension_bounds)
        else:
            ref.validate(task.reward.tension_bounds)
        return ref
    except (ReferenceConfigError, TypeError) as err:
        raise ConfigError(f"reference.{err}" if "=" in str(err).split(":")[0] else f"reference: {err}") from None


NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}"


def check_name(field: str, value: Any) -> str:
    """``value`` if it is a safe folder name (letters, digits, ``_ . + -``; no ``/``, no ``..``)."""
    import re

    text = str(value)
    if re.fullmatch(NAME_PATTERN, text) is None or ".." in text:
        raise ConfigError(f"{field}={text!r}: must be a plain name (letters, digits, '_', '.', '+', '-'; "
                          "no '/' or '..'): it names a folder")
    return text


def check_finite(node: Any, path: str = "") -> None:
    """Refuse any NaN or infinite float anywhere in a config tree (one line naming its key)."""
    import math

    if isinstance(node, dict):
        for k, v in node.items():
            check_finite(v, f"{path}.{k}" if path else str(k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            check_finite(v, f"{path}.{i}")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"{path}={node}: must be a finite number")


def positive_number(v: Any) -> bool:
    """Whether ``v`` reads as a finite number > 0 (the learners' option checks)."""
    try:
        return math.isfinite(float(v)) and float(v) > 0
    except (TypeError, ValueError):
        return False


def finite_number(v: Any) -> bool:
    """Whether ``v`` reads as a finite number."""
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def int_at_least(v: Any, lo: int) -> bool:
    """Whether ``v`` reads as an integer >= ``lo``."""
    try:
        return int(v) == float(v) and int(v) >= lo
    except (TypeError, ValueError):
        return False


def check_int(field: str, value: Any, low: int) -> int:
    """``value`` if it is an integer >= ``low`` (bools refused), else a one-line ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"{field}={value!r}: must be an integer >= {low}")
    return value


def validate(cfg: Any) -> None:
    """Build every part of a composed config that the toolkit knows, raising ConfigError."""
    try:
        tree = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else cfg
    except Exception as err:  # an interpolation that does not resolve
        raise ConfigError(f"config: {str(err).splitlines()[0]}") from None
    if isinstance(tree, dict):
        check_finite({k: v for k, v in tree.items() if k != "hydra"})
        if tree.get("seed") is not None:
            check_int("seed", tree["seed"], 0)
        if "torch_threads" in tree:
            check_int("torch_threads", tree["torch_threads"], 1)
        case = tree.get("case")
        if isinstance(case, dict) and "seed" in case:
            check_int("case.seed", case["seed"], 0)
    for key in ("curriculum", "ablation"):
        node = cfg.get(key) if hasattr(cfg, "get") else None
        if node is not None and hasattr(node, "get") and node.get("name") is not None:
            check_name(f"{key}.name", node.get("name"))
    for key in ("preset_label", "ablation_variant"):
        if hasattr(cfg, "get") and cfg.get(key) is not None:
            check_name(key, cfg.get(key))
    plant = plant_from_cfg(cfg.plant) if "plant" in cfg else PlantParams()
    task = task_from_cfg(cfg.task) if "task" in cfg else TaskSpec()
    limit = max(task.tension_hard_limits[1], task.reward.tension_bounds[1])
    if plant.EA <= limit:
        raise ConfigError(
            f"plant.E={plant.E:g}: web stiffness E*A = {plant.EA:g} N must exceed the largest "
            f"tension the task allows ({limit:g} N, task.tension_hard_limits / reward.tension_bounds)"
        )
    if "case" in cfg and cfg.case is not None:
        try:
            reference_from_cfg(cfg.case.reference, plant, task)
        except ConfigError as err:
            raise ConfigError(f"case.{err}") from None
        check_int("case.n_episodes", cfg.case.n_episodes, 1)
        sec = cfg.case.get("stepped_section")
        if sec is not None and not 1 <= int(sec) <= plant.n_sections:
            raise ConfigError(f"case.stepped_section={sec}: must be in 1..{plant.n_sections}")
        validate_metric_windows(cfg.case.get("metrics") or {})
        from r2r_toolkit.task.mismatch import CaseLineError, disturbance_torque, simulated_line

        try:
            line = to_plain(cfg.case.get("line")) or {}
            unknown = set(line) - {"scale"}
            if unknown:
                raise CaseLineError(f"case.line.{sorted(unknown)[0]}: unknown key; allowed: scale")
            true_plant = simulated_line(plant, line.get("scale"))
            disturbance_torque(to_plain(cfg.case.get("disturbance")), plant.n_sections, task.max_steps, plant.dt)
        except CaseLineError as err:
            raise ConfigError(str(err)) from None
        except PlantConfigError as err:
            raise ConfigError(f"case.line.scale: the simulated line is not valid: {err}") from None
        if true_plant.EA <= limit:
            raise ConfigError(f"case.line.scale.E: the simulated web stiffness {true_plant.EA:g} N must exceed {limit:g} N")


def validate_metric_windows(m: Any) -> None:
    """Raise ConfigError for a bad ``case.metrics`` entry (one line naming it)."""
    from r2r_toolkit.config.schema import SETTLING_BANDS

    band = m.get("settling_band", "step")
    if band not in SETTLING_BANDS:
        raise ConfigError(f"case.metrics.settling_band={band!r}: must be one of {', '.join(SETTLING_BANDS)}")
    for key, lo, hi in (("settling_band_pct", 0.0, 100.0), ("rise_low_pct", 0.0, 100.0), ("rise_high_pct", 0.0, 100.0),
                        ("adjacent_band", 0.0, float("inf")), ("steady_state_fraction", 0.0, 1.0)):
        if key in m:
            val = float(m[key])
            if not (lo < val <= hi):
                raise ConfigError(f"case.metrics.{key}={val}: must be in ({lo:g}, {hi:g}]")
    if "rise_low_pct" in m and "rise_high_pct" in m and not float(m["rise_low_pct"]) < float(m["rise_high_pct"]):
        raise ConfigError(f"case.metrics.rise_low_pct={m['rise_low_pct']}: must be below rise_high_pct={m['rise_high_pct']}")


def env_kwargs(cfg: Any) -> dict:
    """Keyword arguments for :func:`r2r_toolkit.envs.factory.build_line_task` from a config."""
    return {"plant": plant_from_cfg(cfg.plant), "task": task_from_cfg(cfg.task)}
