"""A learned actor's linearisation at a constant reference, beside the reward-optimal LQ gain.

    python tools/linear_gain.py <run dir> [--model last|best] [--tension 30] [--v0 0.01]

The run folder is an ``r2r train`` run that saved ``<model>_actor.npz`` and ``config.yaml``. The
script differentiates the actor (central differences) with respect to the design state
``z = [(T - T_ref) / T_range, (v - v_ref) / v_range, a~_{t-1}]`` at the equilibrium of the reference,
so ``a ~ -K z`` near it, and prints K beside the gain of ``controller=lqr_reward`` (the reward's own
LQ weights) and of the tuned ``controller=lqr``, with each law's expected episode reward on the
linearised line and the bound (``r2r_toolkit.bounds.reward``): exact expectations, no sampling error.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def actor_gain(actor, plant, spec, T_ref: np.ndarray, v0: float) -> np.ndarray:
    """``-d a / d z`` (N, 3N) of a numpy actor at the equilibrium of ``T_ref`` [N], ``v0`` [m/s]."""
    from r2r_toolkit.plant.steady_state import steady_state_velocity
    from r2r_toolkit.task.observation import centralised_observation

    n = plant.n_sections
    v_ref = steady_state_velocity(plant, T_ref, v0)

    def act(z: np.ndarray) -> np.ndarray:
        T = T_ref + z[:n] * spec.T_range
        v = v_ref + z[n:2 * n] * spec.v_range
        obs = centralised_observation(spec, T[None], v[None], T_ref[None], v_ref[None], z[None, 2 * n:],
                                      np.array([0.5]))
        return np.asarray(actor(obs.astype(np.float32))[0], dtype=np.float64)

    # steps well above float32 resolution of the observation, well inside the linear range
    h = np.r_[np.full(n, 1e-4), np.full(n, 2e-3), np.full(n, 1e-3)]
    K = np.zeros((n, 3 * n))
    for j in range(3 * n):
        e = np.zeros(3 * n)
        e[j] = h[j]
        K[:, j] = -(act(e) - act(-e)) / (2 * h[j])
    return K


def tuned_lqr_gain(plant, spec, T_ref: np.ndarray, v_op: np.ndarray) -> np.ndarray:
    """The tuned ``controller=lqr``'s gain (N, 3N) on the design state at ``T_ref`` [N], ``v_op`` [m/s],
    zero on the filter state it does not model."""
    from r2r_toolkit.controllers.factory import controller_yaml
    from r2r_toolkit.controllers.lqr import design

    tuned = controller_yaml("lqr")
    lqr = design(plant, spec, q_tension=tuned.q_tension, q_velocity=tuned.q_velocity, r=tuned.r,
                 T_op=T_ref, v_op=v_op)
    return np.c_[lqr.K, np.zeros((plant.n_sections, plant.n_sections))]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("--model", default="last", choices=("last", "best"))
    p.add_argument("--tension", type=float, default=30.0, help="reference tension on every span [N]")
    p.add_argument("--v0", type=float, default=0.01, help="inlet velocity [m/s]")
    args = p.parse_args(argv)
    from omegaconf import OmegaConf

    from r2r_toolkit.bounds.reward import linear_law_reward, reward_bound, reward_design
    from r2r_toolkit.config.build import plant_from_cfg, task_from_cfg
    from r2r_toolkit.controllers.numpy_actor import NumpyActor

    cfg = OmegaConf.load(args.run / "config.yaml")
    plant, spec = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    n = plant.n_sections
    T_ref = np.full(n, args.tension)
    actor = NumpyActor.load(args.run / f"{args.model}_actor.npz")
    opt = reward_design(plant, spec, T_ref, args.v0)
    laws = {f"{args.model} model": actor_gain(actor, plant, spec, T_ref, args.v0),
            "lqr_reward": opt.K,
            "lqr (tuned; no filter state)": tuned_lqr_gain(plant, spec, T_ref, opt.v_op)}
    np.set_printoptions(precision=4, suppress=True, linewidth=160)
    cols = ", ".join([f"T{i + 1}" for i in range(n)] + [f"v{i + 1}" for i in range(n)] + [f"a~{i + 1}" for i in range(n)])
    print(f"gain K (a = -K z), columns {cols}; z scaled by T_range = {spec.T_range:g} N, v_range = {spec.v_range:g} m/s")
    for name, K in laws.items():
        print(f"{name}:\n{K}")
    bound = reward_bound(plant, spec, T_ref, args.v0)
    print(f"expected episode reward on the linearised line at {args.tension:g} N "
          f"(bound {bound['episode_reward']:.6f}):")
    for name, K in laws.items():
        print(f"  {name:30s} {linear_law_reward(plant, spec, K, T_ref, args.v0):.6f}")


if __name__ == "__main__":
    main()
