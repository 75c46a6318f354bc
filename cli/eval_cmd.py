"""``r2r eval`` and ``r2r tune``: score controllers on seeded test cases; grid-tune baselines."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from r2r_toolkit.config import ConfigError


def _run_dir() -> Path:
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def _evaluate(cfg: Any, names=None):
    from r2r_toolkit.controllers.factory import ControllerConfigError
    from r2r_toolkit.evaluation import evaluate

    try:
        return evaluate(cfg, names)
    except (ControllerConfigError, ValueError) as err:
        raise ConfigError(str(err).splitlines()[0]) from None


def run_eval(cfg: Any) -> dict:
    """Evaluate, print the table, write metrics.json, episodes.csv, trajectories.npz, figures."""
    from r2r_toolkit.evaluation.figures import plot_evaluation
    from r2r_toolkit.evaluation.results import format_table, write_results

    ev = _evaluate(cfg)
    out = _run_dir()
    paths = write_results(ev, out, OmegaConf.to_yaml(cfg))
    print(format_table(ev))
    for name, tr in ev.trajectories.items():
        st = tr.stats[-1] if tr.stats else {}
        if "solve_time_median_s" in st:
            fb = sum(s.get("fallbacks", 0) for s in tr.stats)
            print(f"{name}: solve time median {1e3 * st['solve_time_median_s']:.2f} ms, "
                  f"p95 {1e3 * st['solve_time_p95_s']:.2f} ms (last episode), fallbacks {fb}")
    figs = plot_evaluation(ev, out / "figures", int(cfg.get("figure_episode", 0))) if cfg.get("figures", True) else []
    print(f"wrote {paths['metrics']}, {paths['episodes'].name}, {paths['trajectories'].name}, "
          f"{paths['run'].name}, {paths['table'].name}, {paths['sections'].name}" + (f" and {len(figs)} figures in {out / 'figures'}" if figs else ""))
    return ev.summary


def run_tune(cfg: Any) -> dict:
    """Grid over ``cfg.grids[<controller>]`` on the case; write tune.csv sorted by the objective."""
    import math

    import pandas as pd
    from hydra.core.hydra_config import HydraConfig
    from r2r_cli.checks import tune_grid

    from r2r_toolkit.evaluation.results import _atomic

    name = str(HydraConfig.get().runtime.choices["controller"])
    grid = tune_grid(cfg, name)  # checked before the job too (r2r_cli.checks.check_tune)
    OmegaConf.set_struct(cfg, False)
    cfg.case.n_episodes = int(cfg.episodes)
    rows = []
    keys = list(grid)
    for values in itertools.product(*(grid[k] for k in keys)):
        for k, v in zip(keys, values, strict=True):
            cfg.controller[k] = v
        ev = _evaluate(cfg, [name])
        s = ev.summary[name]
        row = dict(zip(keys, values, strict=True))
        row.update({m: s[m]["mean"] for m in ("episode_reward", "tension_mae", "tension_rmse", "velocity_mae",
                                              "control_smoothness")})
        row["objective"] = s[str(cfg.objective)]["mean"]
        rows.append(row)
        print("  ".join(f"{k}={v:g}" for k, v in zip(keys, values, strict=True)) + f"  {cfg.objective}={row['objective']:.6g}")
    df = pd.DataFrame(rows)
    df["objective"] = df["objective"].map(lambda x: x if math.isfinite(x) else (-math.inf if cfg.maximize else math.inf))
    df = df.sort_values("objective", ascending=not bool(cfg.maximize)).reset_index(drop=True)
    out = _run_dir() / "tune.csv"
    _atomic(out, lambda tmp: df.to_csv(tmp, index=False))
    best = df.iloc[0].to_dict()
    print(f"best {name}: " + ", ".join(f"{k}={best[k]:g}" for k in keys) + f" ({cfg.objective} {best['objective']:.6g})")
    print(f"wrote {out}")
    return best
