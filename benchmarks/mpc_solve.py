"""MPC per-step solve time against the 10 ms control period and the LQR's act() time.

Usage: python benchmarks/mpc_solve.py [--steps 500] [--case nominal|step]
Prints median and p95 of the Clarabel solve time, their ratio to the control period, and the
ratio to the LQR's act() time measured in the same run on the same observations.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
    from r2r_toolkit.controllers import LQRController, MPCController
    from r2r_toolkit.controllers.factory import build_controller
    from r2r_toolkit.evaluation import case_env, rollout

    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--case", default="nominal")
    args = ap.parse_args()
    cfg = compose("eval", [f"case={args.case}", "controller=mpc", f"task.max_steps={args.steps}"])
    env, plant, task = case_env(cfg)
    mpc = build_controller(cfg.controller, plant, task, "mpc")
    assert isinstance(mpc, MPCController)
    tr = rollout(env, mpc, 1, int(cfg.case.seed))
    st = mpc.stats()
    solve = np.asarray(mpc.solve_times)
    lqr = LQRController(plant_from_cfg(cfg.plant), task_from_cfg(cfg.task), q_tension=mpc.model.Q[0, 0],
                        q_velocity=mpc.model.Q[plant.n_sections, plant.n_sections], r=mpc.model.R[0, 0],
                        augment_ema=True)
    obs_list = []
    obs, _ = env.reset(seed=int(tr.seeds[0]))
    for k in range(args.steps):
        obs_list.append(obs)
        obs, *_ = env.step(tr.action[0, k])
    lt = []
    for o in obs_list:
        t0 = time.perf_counter()
        lqr.act(o)
        lt.append(time.perf_counter() - t0)
    lt = np.asarray(lt)
    dt = plant.dt
    med, p95 = np.median(solve), np.percentile(solve, 95)
    print(f"MPC (H={mpc.horizon}, {mpc.solver}) over {solve.size} steps of case {args.case}: "
          f"fallbacks {st['fallbacks']}")
    print(f"  solve time median {1e3 * med:.3f} ms, p95 {1e3 * p95:.3f} ms, max {1e3 * solve.max():.3f} ms")
    print(f"  vs control period {1e3 * dt:.1f} ms: median {med / dt:.3f}x, p95 {p95 / dt:.3f}x of the period")
    print(f"  LQR act() median {1e6 * np.median(lt):.1f} us, p95 {1e6 * np.percentile(lt, 95):.1f} us; "
          f"MPC/LQR median ratio {med / np.median(lt):.0f}x")


if __name__ == "__main__":
    main()
