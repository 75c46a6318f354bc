"""Per-command checks of a composed config, run before any work (one-line ConfigError each).

Shared ones too: group choices (:func:`check_choices`), the type of a value given for a key
without a schema (:func:`check_value_types`), torch devices (:func:`check_device`: CUDA only
where there is CUDA), the options of conf/train.yaml every learner reads
(:func:`check_train_options`) and a tuning grid (:func:`tune_grid`).

:func:`check_command` is called by :func:`r2r_cli.hydra_app.check_overrides` on the composed
config and again inside the Hydra job, so a bad value is refused at composition, never after a
training or an evaluation.
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable, Mapping, Optional, Sequence

from omegaconf import OmegaConf

from r2r_toolkit.config import ConfigError, config_dir, group_options
from r2r_toolkit.config.build import check_int, to_plain

TUNE_OBJECTIVES = ("episode_reward", "tension_mae", "tension_rmse", "velocity_mae", "control_smoothness")
DEVICE_PATTERN = r"cpu|cuda(:\d+)?|mps|auto"
#: top-level keys that take one number or one per span although their default is one number
PER_ELEMENT = ("tension",)


def config_groups() -> list[str]:
    """The config groups of ``conf/`` (its folders), sorted."""
    return sorted(p.name for p in config_dir().iterdir() if p.is_dir() and not p.name.startswith("_"))


def _choices_of(ov: Any) -> list[str]:
    return list(ov.sweep_string_iterator()) if ov.is_sweep_override() else [ov.get_value_element_as_str()]


def check_choices(parsed: Sequence[Any]) -> None:
    """Every group choice of parsed overrides (sweeps too) names a config of its group.

    Parameters
    ----------
    parsed : sequence of hydra Override
        From Hydra's ``OverridesParser``; ``hydra/...`` groups are checked when composing.

    Raises
    ------
    ConfigError
        ``<group>=<value>: unknown choice; valid: ...``.
    """
    groups = config_groups()
    for ov in parsed:
        key = ov.key_or_group
        if key in groups and key != "hydra" and not ov.is_delete():
            valid = group_options(key)
            for value in _choices_of(ov):
                if value not in valid:
                    raise ConfigError(f"{key}={value}: unknown choice; valid: {', '.join(valid)}")


def _kind(default: Any) -> Optional[str]:
    """What a value of a key whose default is ``default`` must be (None: anything)."""
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    if isinstance(default, float):
        return "a number"
    return None


def shown(value: Any) -> str:
    """``value`` as a command line writes it: ``true``, ``null``, ``'text'``, ``[1, 2]``."""
    value = to_plain(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(shown(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {shown(v)}" for k, v in value.items()) + "}"
    return "null" if value is None else repr(value)


def _is(kind: str, value: Any) -> bool:
    if kind == "true or false":
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if kind == "an integer" else isinstance(value, (int, float))


def _typed(cfg: Any, key: str) -> bool:
    """Whether ``key`` lies in a structured (schema-typed) node: Hydra checks its type itself
    (an ``Any`` field there takes a number or a list, such as ``plant.R``)."""
    from omegaconf import DictConfig

    node, _, _ = key.rpartition(".")
    parent = OmegaConf.select(cfg, node, default=None, throw_on_missing=False) if node else cfg
    return isinstance(parent, DictConfig) and OmegaConf.get_type(parent) not in (dict, None)


def check_value_types(config_name: str, parsed: Sequence[Any], cfg: Any,
                      defaults: Optional[Callable[[list[str]], Any]] = None) -> None:
    """A value given for a key without a schema has the type of that key's default.

    The typed groups (plant, task, case, algo=sac, curriculum) are checked by Hydra when it
    composes; the rest of the yaml (``checkpoint.keep``, ``eval.freq``, the fast_sac and ppo
    options, ``bound.*``, ...) is checked here: an integer default takes an integer, a number
    a number, a bool true or false (null, string and list defaults take anything).

    Parameters
    ----------
    config_name : str
        The command's config (``conf/<config_name>.yaml``).
    parsed : sequence of hydra Override
        The overrides of one run (no sweeps).
    cfg : DictConfig
        That run's composed config.
    defaults : callable, optional
        Group-choice overrides -> the config composed with only those (a cache may be given).

    Raises
    ------
    ConfigError
        ``<key>=<value>: must be an integer (its default is 2)``.
    """
    from r2r_toolkit.config import compose

    groups = config_groups()
    keys = [ov.key_or_group for ov in parsed if _sets_a_value(ov, groups)]
    if not keys:
        return
    chosen = [o.input_line for o in parsed if o.key_or_group in groups or "/" in o.key_or_group]
    base = (defaults or (lambda ovs: compose(config_name, ovs)))(chosen)
    for key in keys:
        default = _get(base, key)
        kind = None if _typed(base, key) else _kind(default)
        value = _get(cfg, key)
        if kind is not None and value is not UNRESOLVED and not _is(kind, value):
            raise ConfigError(f"{key}={shown(value)}: must be {kind} (its default is {shown(default)})")


#: what :func:`_get` gives for an interpolation that does not resolve (validate() names it)
UNRESOLVED = object()


def _get(cfg: Any, key: str) -> Any:
    try:
        return OmegaConf.select(cfg, key, default=None, throw_on_missing=False)
    except Exception:
        return UNRESOLVED


def _sets_a_value(ov: Any, groups: Sequence[str]) -> bool:
    """Whether an override sets a value (not a group choice, a deletion, Hydra's own or a
    per-element key)."""
    key = ov.key_or_group
    return not (key in groups or "/" in key or "@" in key or ov.is_delete() or key.startswith("hydra.")
                or key in PER_ELEMENT)


def check_device(field: str, value: Any) -> str:
    """``value`` if it names a torch device this machine has (``cpu``, ``auto``, ``cuda[:i]``, ``mps``).

    Raises
    ------
    ConfigError
        Not a device name, or CUDA (MPS) asked for on a machine without it.
    """
    text = str(value)
    if re.fullmatch(DEVICE_PATTERN, text) is None:
        raise ConfigError(f"{field}={value!r}: must be cpu, cuda, cuda:<index>, mps or auto")
    if text.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ConfigError(f"{field}={text!r}: CUDA is not available on this machine; use cpu (or auto)")
        count = torch.cuda.device_count()
        if ":" in text and int(text.split(":")[1]) >= count:
            raise ConfigError(f"{field}={text!r}: this machine has {count} CUDA device(s): cuda:0..cuda:{count - 1}")
    if text == "mps":
        import torch

        if not torch.backends.mps.is_available():
            raise ConfigError(f"{field}={text!r}: MPS is not available on this machine; use cpu (or auto)")
    return text


def _names(field: str, value: Any, valid: Sequence[str], what: str) -> list[str]:
    """``value`` as a non-empty list of distinct names out of ``valid``."""
    names = to_plain(value)
    if isinstance(names, str) or not isinstance(names, list) or not names:
        raise ConfigError(f"{field}={shown(names)}: must be a non-empty list of {what} names ({', '.join(valid)})")
    for n in names:
        if str(n) not in valid:
            raise ConfigError(f"{field}: {n!r} is not a {what}; valid: {', '.join(valid)}")
    if len(set(map(str, names))) != len(names):
        raise ConfigError(f"{field}={names}: names a {what} twice")
    return [str(n) for n in names]


def check_seeds(field: str, value: Any, each: Optional[str] = None) -> list[int]:
    """``value`` as a non-empty list of distinct integer seeds >= 0 (``each``: how an element is
    named in a message; default ``<field>.<index>``)."""
    seeds = to_plain(value)
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"{field}={shown(seeds)}: must be a non-empty list of integer seeds >= 0")
    for i, s in enumerate(seeds):
        check_int(each or f"{field}.{i}", s, 0)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{field}={seeds}: names a seed twice (each seed is one run folder)")
    return seeds


def _widths(field: str, value: Any) -> None:
    """Hidden-layer widths: a non-empty list of integers >= 1 (None: the key is not there)."""
    widths = to_plain(value)
    if widths is None:
        return
    if not isinstance(widths, list) or not widths or not all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in widths):
        raise ConfigError(f"{field}={shown(widths)}: must be one or more layer widths, integers >= 1")


def check_train_options(cfg: Any) -> None:
    """The options of conf/train.yaml every learner reads, and ``algo.seeds`` / ``algo.curricula``.

    Counts are integers >= 1 (``checkpoint.keep`` too: the newest checkpoint is what a resume
    needs), seeds >= 0, switches true or false, a device this machine has.
    """
    for key, low in (("eval.freq", 1), ("eval.n_episodes", 1), ("eval.seed", 0), ("checkpoint.freq", 1),
                     ("checkpoint.keep", 1), ("verbose", 0)):
        node, _, leaf = key.rpartition(".")
        parent = cfg.get(node) if node else cfg
        if parent is not None and leaf in parent:
            check_int(key, parent[leaf], low)
    for key in ("progress_bar", "eval.baselines"):
        node, _, leaf = key.rpartition(".")
        parent = cfg.get(node) if node else cfg
        if parent is not None and leaf in parent:
            _bool(key, parent[leaf])
    a = cfg.algo
    if "device" in a:
        check_device("algo.device", a.device)
    for key in ("net_arch", "actor.hidden_dims", "critic.hidden_dims"):
        _widths(f"algo.{key}", OmegaConf.select(a, key, default=None))
    if a.get("seeds") is not None:
        check_seeds("algo.seeds", a.seeds)
    if a.get("curricula") is not None:
        _names("algo.curricula", a.curricula, group_options("curriculum"), "curriculum")


def tune_grid(cfg: Any, name: str) -> dict:
    """The grid ``grids.<name>`` of a ``tune`` config: parameter -> non-empty list of numbers.

    Raises
    ------
    ConfigError
        No grid for the controller, an empty grid, a key that is not a parameter of the
        controller, or values that are not a non-empty list of finite numbers.
    """
    grids = cfg.get("grids") or {}
    if name not in grids:
        raise ConfigError(f"controller={name}: no tuning grid; grids exist for {', '.join(grids)}")
    grid = to_plain(grids[name])
    if not isinstance(grid, dict) or not grid:
        raise ConfigError(f"grids.{name}={shown(grid)}: must map parameters of controller {name} to lists of values, "
                          f"e.g. grids.{name}.<parameter>=[1.0,10.0]")
    params = [str(k) for k in cfg.controller if not str(k).startswith("_")]
    for key, values in grid.items():
        if key not in params:
            raise ConfigError(f"grids.{name}.{key}: not a parameter of controller {name}; parameters: {', '.join(params)}")
        ok = isinstance(values, list) and values and all(
            isinstance(v, (int, float)) and math.isfinite(v) for v in values)
        if not ok:
            raise ConfigError(f"grids.{name}.{key}={shown(values)}: must be a non-empty list of finite numbers")
    return grid


def _bool(field: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{field}={value!r}: must be true or false")


def _number(field: str, value: Any, low: float, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (value <= low if strict else value < low):
        raise ConfigError(f"{field}={value!r}: must be a finite number {'>' if strict else '>='} {low:g}")
    return float(value)


def check_zoo(checkpoint: Any) -> None:
    """A ``checkpoint=zoo:<name>`` names an entry of the policy zoo (``r2r zoo`` lists them)."""
    from r2r_toolkit.zoo import is_zoo_ref, resolve

    if is_zoo_ref(checkpoint):
        resolve(str(checkpoint))  # ZooError (a ConfigError) naming the entries


def check_eval(cfg: Any, choices: Mapping[str, Any]) -> None:
    """``figure_episode`` one of the case's episodes, ``figures`` a bool, ``controllers`` known
    controller configs, ``controller.device`` a device this machine has."""
    n = int(cfg.case.n_episodes)
    fe = cfg.get("figure_episode", 0)
    if isinstance(fe, bool) or not isinstance(fe, int) or not 0 <= fe < n:
        raise ConfigError(f"figure_episode={fe!r}: must be an episode index in 0..{n - 1} (case.n_episodes={n})")
    _bool("figures", cfg.get("figures", True))
    if cfg.get("controllers") is not None:
        _names("controllers", cfg.controllers, group_options("controller"), "controller")
    if cfg.get("controller") is not None and "device" in cfg.controller:
        check_device("controller.device", cfg.controller.device)
    check_zoo(cfg.get("checkpoint"))


def check_tune(cfg: Any, choices: Mapping[str, Any]) -> None:
    """``objective`` a metric the grid records, ``episodes`` >= 1, ``maximize`` a bool, and the
    chosen controller's grid (:func:`tune_grid`)."""
    if str(cfg.objective) not in TUNE_OBJECTIVES:
        raise ConfigError(f"objective={cfg.objective!r}: must be one of {', '.join(TUNE_OBJECTIVES)}")
    check_int("episodes", cfg.episodes, 1)
    _bool("maximize", cfg.maximize)
    if choices.get("controller") is not None:
        tune_grid(cfg, str(choices["controller"]))


def check_bound(cfg: Any, choices: Mapping[str, Any]) -> None:
    """The ``bound`` options as :func:`r2r_cli.bound_cmd.options_from_cfg` reads them."""
    from r2r_cli.bound_cmd import options_from_cfg

    options_from_cfg(cfg)


def check_plant(cfg: Any, choices: Mapping[str, Any]) -> None:
    """An operating point the line can hold: 0 < tension < E*A (one value or one per span), v0 > 0."""
    from r2r_cli.plant_cmd import operating_tension

    from r2r_toolkit.config import plant_from_cfg

    plant = plant_from_cfg(cfg.plant)
    operating_tension(cfg.tension, plant.n_sections, plant.EA)
    _number("v0", cfg.v0, 0.0)


def check_report(cfg: Any, choices: Mapping[str, Any]) -> None:
    """``runs`` a list of folders, ``episode`` >= 0, ``evaluate_missing`` a bool, ``baselines``
    controller configs."""
    runs = cfg.runs
    if not isinstance(runs, str) and not all(isinstance(r, str) for r in runs):
        raise ConfigError(f"runs={list(runs)}: must be folder paths")
    check_int("episode", cfg.episode, 0)
    _bool("evaluate_missing", cfg.evaluate_missing)
    if cfg.get("baselines"):
        _names("baselines", cfg.baselines, group_options("controller"), "controller")


def check_export(cfg: Any, choices: Mapping[str, Any]) -> None:
    """``n_verify`` >= 1, ``atol`` finite >= 0, ``seed`` >= 0, ``onnx`` a bool."""
    check_int("n_verify", cfg.n_verify, 1)
    _number("atol", cfg.atol, 0.0, strict=False)
    check_int("seed", cfg.seed, 0)
    _bool("onnx", cfg.onnx)


def check_train(cfg: Any, choices: Mapping[str, Any]) -> None:
    """A training run: every option of its learner (``r2r ablate`` checks its members itself, and
    records a member that fails in its sweep instead of ending the sweep)."""
    from r2r_cli.train_cmd import validate_any_train

    if not cfg.get("resume"):  # a resumed run is checked against its own saved config
        validate_any_train(cfg)


CHECKS: dict[str, Callable[[Any, Mapping[str, Any]], None]] = {
    "eval": check_eval, "tune": check_tune, "bound": check_bound, "inspect_plant": check_plant,
    "report": check_report, "export": check_export, "train": check_train,
}


def _hydra_choices() -> dict:
    from hydra.core.hydra_config import HydraConfig

    return dict(HydraConfig.get().runtime.choices) if HydraConfig.initialized() else {}


def check_command(config_name: str, cfg: Any, choices: Optional[Mapping[str, Any]] = None) -> None:
    """Run the checks of ``config_name`` (if it has any) on a composed config.

    ``choices`` (group -> chosen config, Hydra's ``runtime.choices``) defaults to the running
    Hydra job's.
    """
    check = CHECKS.get(config_name)
    if check is not None:
        check(cfg, _hydra_choices() if choices is None else choices)
