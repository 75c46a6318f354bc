"""MPC per-step time: the condensed solver (controller=mpc) beside the cvxpy reference (mpc_cvxpy).

Usage: python benchmarks/mpc_solve.py [--steps 500] [--cases nominal,step] [--plants three_section,six_section]

For each plant and case, one seeded episode per controller, each driving its own env: median,
p95 and max of the per-step time, its ratio to the 10 ms control period, the cvxpy/fast ratio
measured in the same run, how many steps took the unconstrained shortcut, and the largest
action difference between the two (they solve the same QP). The fast controller's time is its
whole act() (decode, design look-up, QP); the cvxpy one's is its solve call alone.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from r2r_toolkit.config import compose
    from r2r_toolkit.controllers.factory import build_controller
    from r2r_toolkit.cpu import cpu_description
    from r2r_toolkit.evaluation import case_env, rollout

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--cases", default="nominal,step")
    ap.add_argument("--plants", default="three_section,six_section")
    args = ap.parse_args()
    cpu = cpu_description()
    print(f"CPU: {cpu['model']}, {cpu['cores']} cores, features {', '.join(cpu['features']) or 'none of interest'}")
    for plant_name in args.plants.split(","):
        for case in args.cases.split(","):
            cfg = compose("eval", [f"case={case}", f"plant={plant_name}", "controller=mpc",
                                   f"task.max_steps={args.steps}"])
            env, plant, task = case_env(cfg)
            out = {}
            for name in ("mpc", "mpc_cvxpy"):
                from r2r_toolkit.controllers.factory import load_controller_node

                ctrl = build_controller(load_controller_node(cfg, name), plant, task, name)
                tr = rollout(env, ctrl, 1, int(cfg.case.seed))
                out[name] = (np.asarray(ctrl.solve_times), ctrl.stats(), tr)
            dt = plant.dt
            print(f"{plant_name} (N={plant.n_sections}), case {case}, H={ctrl.horizon}, {args.steps} steps:")
            for name, (t, st, _) in out.items():
                med, p95 = np.median(t), np.percentile(t, 95)
                extra = f", unconstrained shortcut {st['unconstrained']}/{st['solves']}" if name == "mpc" else ""
                print(f"  {name:10s} median {1e3 * med:7.3f} ms  p95 {1e3 * p95:7.3f} ms  max {1e3 * t.max():7.3f} ms"
                      f"  ({p95 / dt:.3f}x the period at p95), fallbacks {st['fallbacks']}{extra}")
            tf, tc = out["mpc"][0], out["mpc_cvxpy"][0]
            da = np.nanmax(np.abs(out["mpc"][2].action - out["mpc_cvxpy"][2].action))
            print(f"  ratio mpc_cvxpy / mpc: median {np.median(tc) / np.median(tf):.1f}x, "
                  f"p95 {np.percentile(tc, 95) / np.percentile(tf, 95):.1f}x; max |action difference| {da:.1e}")


if __name__ == "__main__":
    main()
