"""Seeded evaluation: rollouts with shared seeds, metrics, result files, figures."""

from r2r_toolkit.evaluation.harness import Evaluation, case_env, evaluate
from r2r_toolkit.evaluation.metrics import (
    episode_metrics,
    overshoot_pct,
    rise_time,
    settling_time,
    smoothness,
    summarise,
)
from r2r_toolkit.evaluation.rollout import Trajectories, episode_seed, rollout

__all__ = [
    "Evaluation", "Trajectories", "case_env", "episode_metrics", "episode_seed", "evaluate",
    "overshoot_pct", "rise_time", "rollout", "settling_time", "smoothness", "summarise",
]
