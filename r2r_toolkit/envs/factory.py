"""Keyword arguments shared by every environment, turned into one :class:`LineTask`."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import (
    LineTask,
    ReferenceSchedule,
    RewardSpec,
    TaskSpec,
)
from r2r_toolkit.task.references import reference_from_dict

PLANT_FIELDS = tuple(f.name for f in dataclasses.fields(PlantParams) if f.init)
TASK_FIELDS = tuple(f.name for f in dataclasses.fields(TaskSpec) if f.name != "reward")
REWARD_FIELDS = tuple(f.name for f in dataclasses.fields(RewardSpec))

NOMINAL_REFERENCE = ReferenceSchedule(tension=30.0, v0=0.01)


def _refuse_unknown(where: str, given: Mapping[str, Any], allowed) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise TypeError(f"{where}: unknown option {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")


def build_line_task(n_envs: int = 1, **kwargs: Any) -> LineTask:
    """Build the task core from the keyword arguments every env accepts.

    Parameters
    ----------
    n_envs : int
        Batch size.
    **kwargs
        Any :class:`PlantParams` field (``n_sections``, ``E``, ``A``, ``R``, ``J``, ``f_b``,
        ``L``, ``dt``, ``T_in``, ``T_out``, ``integrator``, ``substeps``) or a whole
        ``plant=PlantParams(...)``; any :class:`TaskSpec` field or ``task=TaskSpec(...)``;
        ``reward`` (a :class:`RewardSpec` or a mapping of its fields); ``reference`` (a
        schedule, a distribution or a mapping, default: the nominal 30 N / 0.01 m/s case);
        ``design_plant`` (the line the feed-forward is computed for, when the simulated line
        differs from it) and ``disturbance`` (a (max_steps, N) load torque [N m] added to the
        rollers' torque): see :class:`~r2r_toolkit.task.LineTask`.
    """
    allowed = set(PLANT_FIELDS) | set(TASK_FIELDS) | {"plant", "task", "reward", "reference", "design_plant",
                                                      "disturbance"}
    _refuse_unknown("env", kwargs, allowed)
    plant = kwargs.pop("plant", None)
    plant_kw = {k: kwargs.pop(k) for k in PLANT_FIELDS if k in kwargs}
    if plant is None:
        plant = PlantParams(**plant_kw)
    elif plant_kw:
        plant = plant.with_updates(**plant_kw)
    task = kwargs.pop("task", None)
    reward = kwargs.pop("reward", None)
    task_kw = {k: kwargs.pop(k) for k in TASK_FIELDS if k in kwargs}
    if isinstance(reward, Mapping):
        _refuse_unknown("reward", reward, REWARD_FIELDS)
        reward = RewardSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in reward.items()})
    if reward is not None:
        task_kw["reward"] = reward
    task_kw = {k: tuple(v) if isinstance(v, list) else v for k, v in task_kw.items()}
    task = TaskSpec(**task_kw) if task is None else dataclasses.replace(task, **task_kw)
    reference = kwargs.pop("reference", None) or NOMINAL_REFERENCE
    if isinstance(reference, Mapping):
        reference = reference_from_dict(reference)
    return LineTask(plant, task, reference, n_envs=n_envs, design_plant=kwargs.pop("design_plant", None),
                    disturbance=kwargs.pop("disturbance", None))
