"""Per-command checks of a composed config, run before any work (one-line ConfigError each).

:func:`check_command` is called by :func:`r2r_cli.hydra_app.check_overrides` on the composed
config and again inside the Hydra job, so a bad value is refused at composition, never after a
training or an evaluation.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from r2r_toolkit.config import ConfigError
from r2r_toolkit.config.build import check_int

TUNE_OBJECTIVES = ("episode_reward", "tension_mae", "tension_rmse", "velocity_mae", "control_smoothness")


def _bool(field: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{field}={value!r}: must be true or false")


def _number(field: str, value: Any, low: float, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (value <= low if strict else value < low):
        raise ConfigError(f"{field}={value!r}: must be a finite number {'>' if strict else '>='} {low:g}")
    return float(value)


def check_eval(cfg: Any) -> None:
    """``figure_episode`` must be one of the case's episodes; ``figures`` a bool."""
    n = int(cfg.case.n_episodes)
    fe = cfg.get("figure_episode", 0)
    if isinstance(fe, bool) or not isinstance(fe, int) or not 0 <= fe < n:
        raise ConfigError(f"figure_episode={fe!r}: must be an episode index in 0..{n - 1} (case.n_episodes={n})")
    _bool("figures", cfg.get("figures", True))


def check_tune(cfg: Any) -> None:
    """``objective`` a metric the grid records, ``episodes`` >= 1, ``maximize`` a bool."""
    if str(cfg.objective) not in TUNE_OBJECTIVES:
        raise ConfigError(f"objective={cfg.objective!r}: must be one of {', '.join(TUNE_OBJECTIVES)}")
    check_int("episodes", cfg.episodes, 1)
    _bool("maximize", cfg.maximize)


def check_bound(cfg: Any) -> None:
    """The ``bound`` options as :func:`r2r_cli.bound_cmd.options_from_cfg` reads them."""
    from r2r_cli.bound_cmd import options_from_cfg

    options_from_cfg(cfg)


def check_plant(cfg: Any) -> None:
    """An operating point the line can hold: 0 < tension < E*A (one value or one per span), v0 > 0."""
    from r2r_cli.plant_cmd import operating_tension

    from r2r_toolkit.config import plant_from_cfg

    plant = plant_from_cfg(cfg.plant)
    operating_tension(cfg.tension, plant.n_sections, plant.EA)
    _number("v0", cfg.v0, 0.0)


def check_report(cfg: Any) -> None:
    """``runs`` a list of folders, ``episode`` >= 0, ``evaluate_missing`` a bool."""
    runs = cfg.runs
    if not isinstance(runs, str) and not all(isinstance(r, str) for r in runs):
        raise ConfigError(f"runs={list(runs)}: must be folder paths")
    check_int("episode", cfg.episode, 0)
    _bool("evaluate_missing", cfg.evaluate_missing)


def check_export(cfg: Any) -> None:
    """``n_verify`` >= 1, ``atol`` finite >= 0, ``seed`` >= 0, ``onnx`` a bool."""
    check_int("n_verify", cfg.n_verify, 1)
    _number("atol", cfg.atol, 0.0, strict=False)
    check_int("seed", cfg.seed, 0)
    _bool("onnx", cfg.onnx)


def check_train(cfg: Any) -> None:
    """A training run: every option of its learner (``r2r ablate`` checks its members itself, and
    records a member that fails in its sweep instead of ending the sweep)."""
    from r2r_cli.train_cmd import validate_any_train

    if not cfg.get("resume"):  # a resumed run is checked against its own saved config
        validate_any_train(cfg)


CHECKS: dict[str, Callable[[Any], None]] = {
    "eval": check_eval, "tune": check_tune, "bound": check_bound, "inspect_plant": check_plant,
    "report": check_report, "export": check_export, "train": check_train,
}


def check_command(config_name: str, cfg: Any) -> None:
    """Run the checks of ``config_name`` (if it has any) on a composed config."""
    check = CHECKS.get(config_name)
    if check is not None:
        check(cfg)
