"""Environments over the task core: per-roller PettingZoo and centralised Gymnasium."""

from r2r_toolkit.envs.factory import build_line_task
from r2r_toolkit.task import (
    reference_from_dict,  # the references live in task/; kept here for callers of r2r_toolkit.envs
)

__all__ = ["build_line_task", "reference_from_dict"]
