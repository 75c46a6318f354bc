"""``r2r plant``: equilibrium, feed-forward torques, poles and controllability of a plant."""

from __future__ import annotations

import numpy as np

from r2r_toolkit.config import ConfigError, plant_from_cfg, task_from_cfg
from r2r_toolkit.plant import (
    controllability_rank,
    discretize,
    equilibrium,
    linearize_at_reference,
)


def operating_tension(value, n: int, EA: float) -> np.ndarray:
    """``tension=`` as N values [N]: a scalar for every span or one value per span."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(value) if OmegaConf.is_config(value) else value
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"tension={raw!r}: expected a number or {n} numbers [N]") from None
    shown = float(arr) if arr.ndim == 0 else [float(x) for x in np.ravel(arr)]
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigError(f"tension={[float(x) for x in np.ravel(arr)]}: expected a scalar or {n} values (one per span)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr >= EA):
        raise ConfigError(f"tension={shown}: every value must be in (0, EA={EA:g}) N")
    return arr


def describe_plant(cfg) -> dict:
    """Numbers that characterise the plant at the operating point of ``cfg``."""
    plant = plant_from_cfg(cfg.plant)
    task = task_from_cfg(cfg.task)
    n = plant.n_sections
    T_ref = operating_tension(cfg.tension, n, plant.EA)
    v0 = float(cfg.v0)
    if not np.isfinite(v0) or v0 <= 0:
        raise ConfigError(f"v0={cfg.v0}: must be a finite inlet speed > 0 m/s")
    T, v, u = equilibrium(plant, T_ref, v0)
    cont = linearize_at_reference(plant, T_ref, v0)
    disc = discretize(cont, plant.dt, "euler")
    poles_c = np.linalg.eigvals(cont.A)
    poles_d = np.linalg.eigvals(disc.A)
    return {
        "plant": cfg.plant.name, "n_sections": n, "EA": plant.EA, "tension": T, "velocity": v,
        "feedforward_torque": u, "poles_continuous": poles_c, "poles_discrete_abs": np.abs(poles_d),
        "controllability_rank": controllability_rank(disc), "state_dim": 2 * n,
        "u_scale": task.u_scale, "absolute_mode_feasible": bool(np.all(np.abs(u) <= task.u_scale)),
    }


def print_plant(cfg) -> None:
    """Print :func:`describe_plant` for a composed ``inspect_plant`` config."""
    d = describe_plant(cfg)
    fmt = lambda a, f="{:.6g}": "[" + ", ".join(f.format(x) for x in a) + "]"  # noqa: E731
    print(f"plant {d['plant']}: N = {d['n_sections']}, EA = {d['EA']:.6g} N")
    print(f"equilibrium tension [N]        {fmt(d['tension'])}")
    print(f"equilibrium velocity [m/s]     {fmt(d['velocity'])}")
    print(f"feed-forward torque [N m]      {fmt(d['feedforward_torque'])}")
    print("continuous poles [1/s]         " + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in d["poles_continuous"]))
    print(f"discrete pole radii (Euler)    {fmt(d['poles_discrete_abs'], '{:.6f}')}")
    print(f"controllability rank           {d['controllability_rank']} of {d['state_dim']}")
    verdict = "can" if d["absolute_mode_feasible"] else "CANNOT"
    print(f"absolute torque a*u_scale (u_scale = {d['u_scale']} N m) {verdict} hold this equilibrium")
