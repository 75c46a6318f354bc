"""Find and load result folders: training runs (``r2r train``) and evaluations (``r2r eval``).

A training run folder holds ``config.yaml``, the evaluation curve its learner names
(:attr:`~r2r_toolkit.training.learners.Learner.curve_file`: ``learning_curve.csv`` for
``algo=sac``, ``curve.csv`` for a fast SAC member, ``eval_curve.csv`` for ``algo=ppo``) and, once
finished, ``summary.json`` and ``final_scores.json``; an evaluation folder holds ``metrics.json``
and ``run.json`` (and ``trajectories.npz``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

PAPER_LEARNERS = ("sac", "fast_sac")  # algo labels of the paper's SAC recipe


@dataclass
class TrainingRun:
    """One training run (one curriculum, one seed)."""

    path: Path
    curriculum: str
    seed: int
    total_timesteps: int
    phase_ends: list[float]
    curve: object  # pandas.DataFrame of its evaluation curve: timesteps [env steps], eval_mean_reward
    summary: Optional[dict] = None
    scores: dict[str, dict] = field(default_factory=dict)  # case -> metric -> {mean, std, n}
    variant: Optional[str] = None  # the ablation variant that made it (r2r ablate), if any
    learner: str = "sac"  # algo.label of its config
    diagnostics: object = None  # pandas.DataFrame of diagnostics.csv, where the run has one
    preset: Optional[str] = None  # preset_label of its config (quick: a pipeline check, not a result)
    model_label: str = "sac"  # how its final evaluation labels its models (Learner.model_label; last: <it>_last)

    @property
    def paper_recipe(self) -> bool:
        """Trained with the paper's SAC (SB3, or the fast SAC that equals it)."""
        return self.learner in PAPER_LEARNERS

    @property
    def group(self) -> str:
        """Label of its (learner, curriculum) group in tables and figures."""
        from r2r_toolkit.reporting.tables import CURRICULUM_LABELS

        cur = CURRICULUM_LABELS.get(self.curriculum, self.curriculum)
        label = cur if self.paper_recipe else f"{cur}, {self.learner}"
        return label + (" [pipeline check]" if self.preset == "quick" else "")

    @property
    def finished(self) -> bool:
        return self.summary is not None

    def trajectories(self, case: str) -> Optional[Path]:
        p = self.path / "final_eval" / case / "trajectories.npz"
        return p if p.is_file() else None


@dataclass
class EvalRun:
    """One ``r2r eval`` folder: a case scored for one or more controllers."""

    path: Path
    case: str
    metrics: dict[str, dict]  # controller -> metric -> {mean, std}
    paper: Optional[dict]

    def trajectories(self) -> Optional[Path]:
        p = self.path / "trajectories.npz"
        return p if p.is_file() else None


def _read_json(path: Path) -> Optional[dict]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_metrics(path: Path) -> dict:
    """A ``metrics.json`` ({controller: {metric: {mean, std, ...}}}), or a one-line ConfigError.

    A file that is not JSON or lacks a metric's ``mean``/``std`` is refused, not skipped: a
    report must not silently leave out a result.
    """
    from r2r_toolkit.errors import ConfigError

    try:
        d = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigError(f"runs: {path} is not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(d, dict):
        raise ConfigError(f"runs: {path} must map controllers to metrics, got {type(d).__name__}")
    for ctrl, metrics in d.items():
        if not isinstance(metrics, dict):
            raise ConfigError(f"runs: {path}: {ctrl} must map metric names to summaries")
        for name, m in metrics.items():
            if not isinstance(m, dict) or "mean" not in m or "std" not in m:
                raise ConfigError(f"runs: {path}: {ctrl}.{name} lacks a mean and std")
            for key in ("mean", "std"):
                v = m[key]
                if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                    raise ConfigError(f"runs: {path}: {ctrl}.{name}.{key}={v!r} is not a number")
    return d


def load_training_run(path: Path) -> Optional[TrainingRun]:
    """Load a training run folder, or ``None`` if ``path`` is not one."""
    import pandas as pd
    from omegaconf import OmegaConf

    from r2r_toolkit.errors import ConfigError
    from r2r_toolkit.training.learners import learner_for

    path = Path(path)
    if not (path / "config.yaml").is_file():
        return None
    cfg = OmegaConf.load(path / "config.yaml")
    if not OmegaConf.is_dict(cfg) or "curriculum" not in cfg or "algo" not in cfg:
        return None
    try:
        trainer = learner_for(cfg.algo)
    except ConfigError as err:
        raise ConfigError(f"runs: {path / 'config.yaml'}: {err}") from None
    curve = trainer.read_curve(path)
    if curve is None:  # not a run's own folder (a lockstep run's top folder, Hydra's .hydra/)
        return None
    summary = _read_json(path / "summary.json")
    scores = {}
    for case, res in (_read_json(path / "final_scores.json") or {}).items():
        if isinstance(res, dict) and "summary" in res:
            scores[case] = res["summary"]
    ends = [float(ph["end"]) for ph in cfg.curriculum.phases]
    variant = cfg.get("ablation_variant")
    learner = str(cfg.algo.get("label") or cfg.algo.get("name") or "sac")
    diag = pd.read_csv(path / "diagnostics.csv") if (path / "diagnostics.csv").is_file() else None
    return TrainingRun(path, str(cfg.curriculum.name), int(cfg.seed), trainer.total_timesteps(cfg.algo), ends, curve,
                       summary, scores, None if variant is None else str(variant), learner, diag,
                       None if cfg.get("preset_label") is None else str(cfg.preset_label),
                       str(getattr(trainer, "model_label", "sac")))


def load_eval_run(path: Path) -> Optional[EvalRun]:
    """Load an evaluation folder, or ``None`` if ``path`` is not one."""
    path = Path(path)
    if not (path / "metrics.json").is_file():
        return None
    metrics = read_metrics(path / "metrics.json")
    run = _read_json(path / "run.json")
    if run is None:
        return None
    return EvalRun(path, str(run.get("case")), metrics, run.get("paper"))


def discover(paths: Iterable[Path]) -> tuple[list[TrainingRun], list[EvalRun]]:
    """Every training run and evaluation folder at or below ``paths`` (sorted, deduplicated).

    The ``final_eval/<case>`` folders inside a training run are part of that run, not
    separate evaluations.
    """
    train, evals, seen = [], [], set()
    for root in paths:
        root = Path(root)
        if not root.exists():
            raise FileNotFoundError(f"runs: {root} does not exist")
        candidates = [root] + sorted(p.parent for p in root.rglob("config.yaml")) + sorted(
            p.parent for p in root.rglob("metrics.json"))
        for c in candidates:
            c = c.resolve()
            if c in seen:
                continue
            seen.add(c)
            if c.parent.name == "final_eval" or c.parent.parent.name == "final_eval":
                continue
            tr = load_training_run(c)
            if tr is not None:
                train.append(tr)
                continue
            ev = load_eval_run(c)
            if ev is not None:
                evals.append(ev)
    return train, evals


def load_trajectories(path: Path, controller: str) -> dict[str, np.ndarray]:
    """The arrays of one controller from a ``trajectories.npz`` (keys ``<controller>__<field>``)."""
    with np.load(path) as z:
        out = {k.split("__", 1)[1]: z[k] for k in z.files if k.startswith(f"{controller}__")}
        out["dt"] = float(z["dt"])
    return out
