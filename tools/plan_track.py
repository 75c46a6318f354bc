"""Plan a step's transient on the front of the line MAE, then track the plan with the tuned LQR.

    python tools/plan_track.py [--cap N] [eval overrides ...]      # default: case=step, cap 1.582 N

At the first step of the tension reference the controller solves the LP of
``bound.front_step_mae`` (docs/bounds.md) from the equilibrium of the reference before the step, on
the design line, noise-free: the least line MAE at a cap on the stepped section's MAE. It then
applies the planned actions plus the tuned LQR's feedback on the deviation from the planned
trajectory. Before the step it is the LQR. The tool scores it beside the LQR on the case's own
episodes (every section's MAE, the line MAE) and prints a markdown table. It asks whether a causal
feedback controller reaches the front (``case.noise=false``) and what the case's process noise
costs it. It is a probe, not a controller of ``conf/controller``. It plans for a step from
equilibrium of one section's tension, and on any other reference change it stays the LQR.
"""

from __future__ import annotations

import argparse

import numpy as np

from r2r_toolkit.controllers.lqr import LQRController


def tuned_lqr_weights() -> dict:
    """The weights of ``controller=lqr`` (conf/controller/lqr.yaml, as the factory loads it)."""
    from r2r_toolkit.controllers.factory import controller_yaml

    node = controller_yaml("lqr")
    return {k: float(node[k]) for k in ("q_tension", "q_velocity", "r")}


class PlanTracker(LQRController):
    """The tuned LQR, which on a one-section tension step follows the front's plan (module docstring).

    Parameters
    ----------
    plant, spec
        The design line and the task.
    v0 : float
        The inlet velocity [m/s] the plan starts from (the case's ``reference.v0``).
    step_mae_cap : float
        Cap [N] on the stepped section's MAE over the episode, as in ``bound.front_step_mae``.
    feedback : bool
        Add the LQR's feedback on the deviation from the plan (False: the plan open loop).
    """

    name = "plan_track"

    def __init__(self, plant, spec, v0: float, step_mae_cap: float, feedback: bool = True, **weights) -> None:
        super().__init__(plant, spec, **(weights or tuned_lqr_weights()))
        self.v0, self.cap, self.feedback = float(v0), float(step_mae_cap), feedback
        self._plans: dict = {}
        self.plans_made = 0

    def reset(self) -> None:
        super().reset()
        self.k, self.prev_ref, self.plan = 0, None, None

    def _plan(self, before: np.ndarray, after: np.ndarray, k_step: int):
        from r2r_toolkit.bounds import front_plan
        from r2r_toolkit.task import ReferenceSchedule, ReferenceStep

        changed = np.flatnonzero(np.abs(after - before) > 1e-9)
        key = (tuple(np.round(before, 9)), tuple(np.round(after, 9)), k_step)
        if len(changed) != 1:  # only a one-section step is planned
            return None
        if key not in self._plans:
            j = int(changed[0])
            ref = ReferenceSchedule(tension=tuple(float(x) for x in before), v0=self.v0,
                                    steps=(ReferenceStep(k_step * self.plant.dt, float(after[j]), j + 1),))
            _, k_s, actions, ro = front_plan(self.plant, self.spec, ref, j, self.cap)
            self._plans[key] = (k_s, actions, ro)
            self.plans_made += 1
        return self._plans[key]

    def act(self, obs: np.ndarray) -> np.ndarray:
        d = self.decode(obs)
        if self.prev_ref is not None and np.any(np.abs(d.T_ref - self.prev_ref) > 1e-9):
            self.plan = self._plan(self.prev_ref, d.T_ref, self.k)
        self.prev_ref = d.T_ref.copy()
        k, self.k = self.k, self.k + 1
        if self.plan is None or not 0 <= k - self.plan[0] < len(self.plan[1]):
            return super().act(obs)
        k_s, actions, ro = self.plan
        if not self.feedback:
            return np.clip(actions[k - k_s], -1.0, 1.0)
        m = self.model_for(d)  # the LQR at the reference in force; its state: the deviation from the plan
        z = np.concatenate([(d.T - ro.T[k]) / self.spec.T_range, (d.v - ro.v[k]) / self.spec.v_range])
        return np.clip(actions[k - k_s] - m.K @ z, -1.0, 1.0)


def scores(cfg, controllers: dict) -> dict[str, tuple[np.ndarray, float]]:
    """Every controller's MAE per section [N] and mean episode reward on ``cfg.case``'s episodes (the
    same seeds for all), by the evaluation harness's own metrics."""
    from r2r_toolkit.evaluation.harness import case_env
    from r2r_toolkit.evaluation.metrics import episode_metrics, summarise
    from r2r_toolkit.evaluation.rollout import rollout

    env, plant, _ = case_env(cfg)
    out = {}
    for name, ctrl in controllers.items():
        tr = rollout(env, ctrl, int(cfg.case.n_episodes), int(cfg.case.seed))
        m = summarise([episode_metrics(tr, e) for e in range(tr.n_episodes)])
        sections = np.array([m[f"tension_mae_s{i + 1}"]["mean"] for i in range(plant.n_sections)])
        out[name] = (sections, m["episode_reward"]["mean"])
    return out


def section_errors(cfg, controllers: dict) -> dict[str, np.ndarray]:
    """Every controller's MAE per section [N] on ``cfg.case``'s episodes (the same seeds for all)."""
    return {name: e for name, (e, _) in scores(cfg, controllers).items()}


def tuned_lqr(cfg, plant, task):
    """``controller=lqr`` as the harness builds it."""
    from r2r_toolkit.controllers.factory import build_controller, load_controller_node

    return build_controller(load_controller_node(cfg, "lqr"), plant, task, "lqr")


def main(argv: list[str] | None = None) -> None:
    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cap", type=float, default=1.582, help="cap on the stepped section's MAE [N] (default 1.582)")
    p.add_argument("overrides", nargs="*", help="r2r eval overrides (default case=step)")
    a = p.parse_args(argv)
    overrides = a.overrides if any(o.startswith("case=") for o in a.overrides) else ["case=step", *a.overrides]
    cfg = compose("eval", overrides)
    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    if not bool(cfg.case.noise):
        import dataclasses

        task = dataclasses.replace(task, noise_std=0.0)
    v0 = float(cfg.case.reference.v0)
    tracker = PlanTracker(plant, task, v0, a.cap)
    errs = section_errors(cfg, {"lqr": tuned_lqr(cfg, plant, task), f"plan_track (cap {a.cap:g} N)": tracker})
    sec = cfg.case.get("stepped_section")
    n = plant.n_sections
    print(f"case {cfg.case.name}, noise {'on' if cfg.case.noise else 'off'}, {cfg.case.n_episodes} episodes")
    print("| controller | " + " | ".join(f"section {i + 1} MAE (N)" for i in range(n)) + " | line MAE (N) |")
    print("|---|" + "---|" * (n + 1))
    for name, e in errs.items():
        print(f"| {name} | " + " | ".join(f"{x:.4f}" for x in e) + f" | {e.mean():.5f} |")
    first = int(round(1.0 / plant.dt))
    for k_s, actions, _ in tracker._plans.values():
        share = (np.abs(actions[:first]) >= 1.0 - 1e-3).mean(axis=0)
        print(f"plan made at step {k_s}: share of its actions at the torque bound in the first second, per roller: "
              + ", ".join(f"{x:.0%}" for x in share))
    if sec is None or not tracker._plans:
        print("(no one-section step: no plan was made, plan_track is the LQR)")


if __name__ == "__main__":
    main()
