"""``r2r plant``: equilibrium, feed-forward torques, poles and controllability of a plant."""

from __future__ import annotations

import numpy as np

from r2r_toolkit.config import plant_from_cfg, task_from_cfg
from r2r_toolkit.plant import (
    controllability_rank,
    discretize,
    equilibrium,
    linearize_at_reference,
)


def describe_plant(cfg) -> dict:
    """Numbers that characterise the plant at the operating point of ``cfg``."""
    plant = plant_from_cfg(cfg.plant)
    task = task_from_cfg(cfg.task)
    n = plant.n_sections
    T_ref = np.full(n, float(cfg.tension))
    T, v, u = equilibrium(plant, T_ref, float(cfg.v0))
    cont = linearize_at_reference(plant, T_ref, float(cfg.v0))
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
