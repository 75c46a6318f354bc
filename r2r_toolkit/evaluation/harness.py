"""Evaluate controllers on a test case from a composed ``eval`` config."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from r2r_toolkit.evaluation.metrics import episode_metrics, summarise
from r2r_toolkit.evaluation.rollout import Trajectories, rollout


@dataclass
class Evaluation:
    """Results of one case for several controllers (in evaluation order)."""

    case: str
    trajectories: dict[str, Trajectories]
    per_episode: dict[str, list[dict[str, float]]]
    summary: dict[str, dict[str, dict[str, float]]]
    paper: dict | None
    stepped_section: int | None
    paper_omitted: str | None = None  # why the case's paper columns are not shown


def case_env(cfg: Any):
    """The centralised env, the design plant and the task of ``cfg`` (plant, task and case nodes).

    The env simulates the case's line (``case.line.scale``, see :mod:`r2r_toolkit.task.mismatch`)
    with its disturbances; the returned plant is the design line the controllers are built for.
    """
    from r2r_toolkit.config import plant_from_cfg, reference_from_cfg, task_from_cfg
    from r2r_toolkit.config.build import to_plain
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.task.mismatch import disturbance_torque, simulated_line

    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    if not bool(cfg.case.noise):
        task = dataclasses.replace(task, noise_std=0.0)
    ref = reference_from_cfg(cfg.case.reference, plant, task)
    line = to_plain(cfg.case.get("line")) or {}
    true_plant = simulated_line(plant, line.get("scale"))
    dist = disturbance_torque(to_plain(cfg.case.get("disturbance")), plant.n_sections, task.max_steps, plant.dt)
    extra = {} if true_plant is plant else {"design_plant": plant}
    env = CentralisedR2REnv(plant=true_plant, task=task, reference=ref, disturbance=dist, **extra)
    return env, plant, task


def controller_names(cfg: Any) -> list[str]:
    """The controllers to evaluate: ``cfg.controllers`` (a list) or the chosen ``controller``."""
    names = cfg.get("controllers")
    if names:
        return [str(n) for n in (names if not isinstance(names, str) else names.strip("[]").split(","))]
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return [str(HydraConfig.get().runtime.choices["controller"])]
    return [str(cfg.get("controller_name") or "controller")]


def evaluate(cfg: Any, names: list[str] | None = None, nodes: dict[str, Any] | None = None) -> Evaluation:
    """Run every controller of ``cfg`` on its case (same seeds) and compute the metrics.

    ``nodes`` gives the controller node of a name that is not a ``conf/controller`` entry (e.g.
    two models of one run, labelled apart)."""
    from r2r_toolkit.controllers.factory import build_controller, load_controller_node

    names = names or controller_names(cfg)
    env, plant, task = case_env(cfg)
    sec = cfg.case.get("stepped_section")
    windows = dict(cfg.case.get("metrics") or {})
    trajs, per_ep, summ = {}, {}, {}
    for name in names:
        if nodes and name in nodes:
            node = nodes[name]
        elif len(names) == 1 and not cfg.get("controllers"):
            node = cfg.controller
        else:
            node = load_controller_node(cfg, name)
        ctrl = build_controller(node, plant, task, name)
        tr = rollout(env, ctrl, int(cfg.case.n_episodes), int(cfg.case.seed))
        trajs[name] = tr
        per_ep[name] = [episode_metrics(tr, e, sec, windows) for e in range(tr.n_episodes)]
        summ[name] = summarise(per_ep[name])
    paper = cfg.case.get("paper")
    from omegaconf import OmegaConf

    paper = OmegaConf.to_container(paper, resolve=True) if paper is not None and OmegaConf.is_config(paper) else paper
    omitted = None
    if paper:
        omitted = paper_mismatch(cfg)
        paper = None if omitted else paper
    return Evaluation(str(cfg.case.name), trajs, per_ep, summ, paper, None if sec is None else int(sec), omitted)


def paper_mismatch(cfg: Any) -> str | None:
    """Why the paper's numbers of ``cfg.case`` do not apply (None when they do).

    They apply only to the case as the paper defines it: the case file's reference, noise and
    line, on the paper's plant and task (the defaults of the ``eval`` config).
    """
    from omegaconf import OmegaConf

    from r2r_toolkit.config import compose

    try:
        base = compose("eval", [f"case={cfg.case.name}"])
    except Exception:
        return f"case {cfg.case.name} is not one of conf/case"
    plain = lambda node: OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node  # noqa: E731
    for key, a, b in (("case.reference", cfg.case.reference, base.case.reference),
                      ("case.noise", cfg.case.get("noise", True), base.case.get("noise", True)),
                      ("case.line", cfg.case.get("line"), base.case.get("line")),
                      ("plant", cfg.get("plant"), base.plant), ("task", cfg.get("task"), base.task)):
        if plain(a) != plain(b):
            return f"{key} differs from the paper's case"
    return None


def act_time_stats(tr: Trajectories) -> dict[str, float]:
    """Median and p95 of the controller's act() wall time [s]."""
    a = tr.act_time[np.isfinite(tr.act_time)]
    return {"act_time_median_s": float(np.median(a)), "act_time_p95_s": float(np.percentile(a, 95))}
