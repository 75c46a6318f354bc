"""``r2r bound``: the physical limits of a case on a plant, printed and written to bounds.json."""

from __future__ import annotations

import math
import os

from r2r_toolkit.config import ConfigError, plant_from_cfg, task_from_cfg, to_plain

OPTION_KEYS = ("rise_horizon", "max_run_up", "adjacent_limits", "iterations", "torque_margin", "tracking",
               "front_step_mae")


def options_from_cfg(cfg):
    """:class:`r2r_toolkit.bounds.BoundOptions` from the ``bound`` node, with one-line errors."""
    from r2r_toolkit.bounds import BoundOptions

    d = dict(to_plain(cfg.get("bound", {}) or {}))
    unknown = sorted(set(d) - set(OPTION_KEYS))
    if unknown:
        raise ConfigError(f"bound.{unknown[0]}: unknown option; allowed: {', '.join(OPTION_KEYS)}")
    from r2r_toolkit.config.build import check_int

    if "iterations" in d:
        check_int("bound.iterations", d["iterations"], 1)
    if d.get("rise_horizon") is not None:  # null: to the end of the episode (the bound)
        check_int("bound.rise_horizon", d["rise_horizon"], 1)
    if d.get("max_run_up") is not None:  # null: every run-up the horizon allows (the bound); 0 searches none
        check_int("bound.max_run_up", d["max_run_up"], 1)
    m = d.get("torque_margin", 0.0)
    if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or m < 0:
        raise ConfigError(f"bound.torque_margin={m!r}: must be a finite number >= 0")
    if not isinstance(d.get("tracking", True), bool):
        raise ConfigError(f"bound.tracking={d['tracking']!r}: must be true or false")
    lims = d.get("adjacent_limits")
    if lims is not None:
        if isinstance(lims, (str, int, float)):
            raise ConfigError(f"bound.adjacent_limits={lims!r}: must be a list of null or limits > 0 N")
        ok = all(x is None or (not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x > 0)
                 for x in lims)
        if not ok or not lims:
            raise ConfigError(f"bound.adjacent_limits={list(lims)}: each must be null or a finite limit > 0 N")
        if len(set(lims)) != len(lims):  # each limit is one variant of the result, named by its limit
            from r2r_cli.checks import shown

            raise ConfigError(f"bound.adjacent_limits={shown(lims)}: each limit at most once")
        d["adjacent_limits"] = tuple(None if x is None else float(x) for x in lims)
    caps = d.get("front_step_mae")
    if caps is not None:
        if isinstance(caps, (str, int, float)) or not all(
                not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in caps):
            raise ConfigError(f"bound.front_step_mae={caps!r}: must be a list of caps > 0 N on the stepped "
                              "section's MAE (empty: no front)")
        d["front_step_mae"] = tuple(float(x) for x in caps)
    return BoundOptions(**d)


def run_bound(cfg) -> dict:
    """Compute, print and save the bounds of the composed ``bound`` config."""
    from hydra.core.hydra_config import HydraConfig

    from r2r_toolkit.bounds import compute_bounds, save_bounds
    from r2r_toolkit.bounds.report import render_text

    plant = plant_from_cfg(cfg.plant)
    task = task_from_cfg(cfg.task)
    if task.action_mode != "residual":
        raise ConfigError(f"task.action_mode={task.action_mode}: bounds need the residual reading "
                          "(the literal one is checked inside every bound)")
    opts = options_from_cfg(cfg)
    result = compute_bounds(plant, task, cfg.case, opts)
    result["plant"] = str(cfg.plant.name)
    out_dir = HydraConfig.get().runtime.output_dir
    path = os.path.join(out_dir, "bounds.json")
    save_bounds(result, path)
    print(render_text(result))
    print(f"wrote {path}")
    return result
