"""Environments over the task core: per-roller PettingZoo and centralised Gymnasium."""

from r2r_toolkit.envs.factory import build_line_task, reference_from_dict

__all__ = ["build_line_task", "reference_from_dict"]
