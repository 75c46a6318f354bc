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


def case_env(cfg: Any):
    """The centralised env, plant and task of ``cfg`` (plant, task and case nodes)."""
    from r2r_toolkit.config import plant_from_cfg, reference_from_cfg, task_from_cfg
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    if not bool(cfg.case.noise):
        task = dataclasses.replace(task, noise_std=0.0)
    ref = reference_from_cfg(cfg.case.reference, plant, task)
    return CentralisedR2REnv(plant=plant, task=task, reference=ref), plant, task


def controller_names(cfg: Any) -> list[str]:
    """The controllers to evaluate: ``cfg.controllers`` (a list) or the chosen ``controller``."""
    names = cfg.get("controllers")
    if names:
        return [str(n) for n in (names if not isinstance(names, str) else names.strip("[]").split(","))]
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return [str(HydraConfig.get().runtime.choices["controller"])]
    return [str(cfg.get("controller_name") or "controller")]


def evaluate(cfg: Any, names: list[str] | None = None) -> Evaluation:
    """Run every controller of ``cfg`` on its case (same seeds) and compute the metrics."""
    from r2r_toolkit.controllers.factory import build_controller, load_controller_node

    names = names or controller_names(cfg)
    env, plant, task = case_env(cfg)
    sec = cfg.case.get("stepped_section")
    windows = dict(cfg.case.get("metrics") or {})
    trajs, per_ep, summ = {}, {}, {}
    for name in names:
        node = cfg.controller if (len(names) == 1 and not cfg.get("controllers")) else load_controller_node(cfg, name)
        ctrl = build_controller(node, plant, task, name)
        tr = rollout(env, ctrl, int(cfg.case.n_episodes), int(cfg.case.seed))
        trajs[name] = tr
        per_ep[name] = [episode_metrics(tr, e, sec, windows) for e in range(tr.n_episodes)]
        summ[name] = summarise(per_ep[name])
    paper = cfg.case.get("paper")
    from omegaconf import OmegaConf

    paper = OmegaConf.to_container(paper, resolve=True) if paper is not None and OmegaConf.is_config(paper) else paper
    return Evaluation(str(cfg.case.name), trajs, per_ep, summ, paper, None if sec is None else int(sec))


def act_time_stats(tr: Trajectories) -> dict[str, float]:
    """Median and p95 of the controller's act() wall time [s]."""
    a = tr.act_time[np.isfinite(tr.act_time)]
    return {"act_time_median_s": float(np.median(a)), "act_time_p95_s": float(np.percentile(a, 95))}
