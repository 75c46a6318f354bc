"""The learners ``r2r train`` can run, each chosen by the ``_target_`` of its ``conf/algo`` entry.

A learner is a :class:`Learner`: where its validation, training, resume check and run-dir
layout live, which ``conf/controller`` entry scores its runs, and whether it runs several seeds
and curricula in lockstep. ``r2r train``, ``r2r train resume=``, ``r2r ablate``, the final
scores of a run and ``r2r report`` reach a learner only through it; nothing else dispatches on
a learner's name.

Adding a learner is one module plus one ``conf/algo`` entry:

1. a module (e.g. ``r2r_toolkit/training/td3.py``) with ``validate(cfg)`` (one-line
   :class:`~r2r_toolkit.errors.ConfigError`), ``train(cfg, run_dir) -> dict`` (writes
   ``config.yaml``, its curve and ``summary.json`` into the run dir), ``resume_point(run_dir)``
   (the checkpoint a resume continues from, read and checked; None when there is none), a
   ``conf/controller`` entry that loads its models and a ``model_file(checkpoint, model)``
   giving the file of a run dir's ``best`` / ``last`` model, and in it
   ``TD3 = Learner("r2r_toolkit.training.td3:validate", "r2r_toolkit.training.td3:train", ...)``;
2. ``conf/algo/td3.yaml`` with ``_target_: r2r_toolkit.training.td3.TD3``, ``name``, ``label``
   and its options.

Functions are named ``"module:function"`` and imported only when called, so choosing a learner
loads nothing heavy (the three below live here for that reason).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence, Union

from r2r_toolkit.errors import ConfigError

PathLike = Union[str, Path]


def _function(path: str):
    """The function ``"module:function"`` names (imported now)."""
    import importlib

    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


def _hydra_run_dir() -> str:
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.output_dir


@dataclass(frozen=True)
class Learner:
    """A learner: its functions (``"module:function"``), its run-dir layout and its scoring.

    Parameters
    ----------
    validate_fn : str
        ``validate(cfg)``: a one-line ConfigError on a bad option, before any work.
    train_fn : str
        ``train(cfg, run_dir) -> dict``: trains (or, with ``cfg.resume``, continues) a run; the summary.
    resume_fn : str
        ``resume_point(run_dir) -> Path | None``: what a resume reads (its checkpoint, loaded and
        checked: a one-line ConfigError on a broken one), None when the run has no checkpoint yet.
    model_fn : str
        ``model_file(checkpoint, model) -> Path``: the file of a run dir's ``best`` or ``last``
        model, as ``controller`` loads it.
    controller : str
        The ``conf/controller`` entry that scores a run (``r2r eval controller=<it> checkpoint=<run dir>``).
    curve_file : str
        The run's evaluation curve (CSV), read by ``r2r report``.
    curve_columns : tuple of (str, str)
        Its columns renamed to the report's ``timesteps`` [env steps] and ``eval_mean_reward``.
    steps_fn : str, optional
        ``total(algo) -> int``: env steps of a run; None: ``algo.total_timesteps``.
    lockstep_fn : str, optional
        ``pays(algo) -> bool``: whether ``r2r ablate`` trains an ablation's members in one process
        (``algo.seeds`` x ``algo.curricula``); None: not a lockstep learner, one run per process.
        A lockstep learner's ``train`` takes ``finalize=False`` (train only).
    members_fn : str, optional
        Lockstep: ``finalize(cfg, run_dir) -> list[str]``: each member's ``config.yaml`` and its
        final scores (those not scored yet); one status line per member.
    scores_in_train : bool
        ``train`` writes ``final_scores.json`` itself; else :meth:`train` scores the run after it.
    run_dir_from_hydra : bool
        ``train`` needs the run folder: the Hydra job's output dir when none is given.
    model_label : str
        How the final evaluation labels the run's models (``<label>``, ``<label>_last``).
    """

    validate_fn: str
    train_fn: str
    resume_fn: str
    model_fn: str
    controller: str
    curve_file: str = "learning_curve.csv"
    curve_columns: tuple[tuple[str, str], ...] = ()
    steps_fn: Optional[str] = None
    lockstep_fn: Optional[str] = None
    members_fn: Optional[str] = None
    scores_in_train: bool = True
    run_dir_from_hydra: bool = False
    model_label: str = "sac"

    # ------------------------------------------------------------------ configuring and training
    @property
    def lockstep(self) -> bool:
        """Several seeds and curricula in one process (``algo.seeds`` / ``algo.curricula``)."""
        return self.lockstep_fn is not None

    def validate(self, cfg: Any) -> None:
        """Refuse a bad option of ``cfg`` with a one-line ConfigError."""
        _function(self.validate_fn)(cfg)

    def in_one_process(self, algo: Any) -> bool:
        """Whether ``r2r ablate`` should train the members of a variant together (lockstep learners)."""
        return self.lockstep and bool(_function(self.lockstep_fn)(algo))

    def train(self, cfg: Any, run_dir: Optional[str] = None) -> dict:
        """Train (``cfg.resume``: continue) a run and score it on ``final_eval.cases``; its summary."""
        if run_dir is None and self.run_dir_from_hydra:
            run_dir = _hydra_run_dir()
        summary = _function(self.train_fn)(cfg, run_dir)
        if not self.scores_in_train:
            scores = self.final_scores(Path(str(cfg.get("resume") or run_dir)))
            if scores is not None and isinstance(summary, dict):
                summary["final_scores"] = scores
        return summary

    def train_members(self, cfg: Any, run_dir: str) -> dict:
        """Lockstep: train every member of ``run_dir`` without scoring them (:meth:`score_members` does)."""
        if not self.lockstep:
            raise ConfigError(f"algo._target_={self.train_fn}: not a lockstep learner (no algo.seeds x algo.curricula)")
        return _function(self.train_fn)(cfg, run_dir, finalize=False)

    def score_members(self, cfg: Any, run_dir: PathLike) -> list[str]:
        """Lockstep: give each member of ``run_dir`` its config and final scores; status lines."""
        return list(_function(self.members_fn)(cfg, Path(run_dir)))

    def resume_point(self, run_dir: PathLike) -> Optional[Path]:
        """The checkpoint resuming ``run_dir`` reads (checked), or None when it has none."""
        return _function(self.resume_fn)(Path(run_dir))

    # ------------------------------------------------------------------ scoring and reporting
    def evaluation(self, run_dir: PathLike, model: str = "best") -> tuple[str, Path]:
        """(``conf/controller`` name, model file) that score ``run_dir``'s ``best`` or ``last`` model."""
        return self.controller, Path(_function(self.model_fn)(run_dir, model))

    def score(self, run_dir: PathLike, cfg: Any, cases: Sequence[str], n_episodes: Optional[int] = None,
              model: str = "best", controller: Optional[str] = None) -> dict[str, Any]:
        """Score the run's model on ``cases`` through the harness (:func:`~r2r_toolkit.training.scoring.score_model`).

        ``controller`` overrides the conf/controller entry that loads the model file.
        """
        from r2r_toolkit.training.scoring import score_model

        name, checkpoint = self.evaluation(run_dir, model)
        return score_model(Path(run_dir), cfg, cases, controller or name, checkpoint, n_episodes)

    def final_scores(self, run_dir: PathLike) -> Optional[dict[str, Any]]:
        """Score a trained run on its ``config.yaml``'s ``final_eval.cases``; write ``final_scores.json``.

        Returns None (and writes nothing) where its config has no ``final_eval`` or turns it off.
        """
        from omegaconf import OmegaConf

        from r2r_toolkit.training.checkpoint import atomic_write_json

        run_dir = Path(run_dir)
        cfg = OmegaConf.load(run_dir / "config.yaml")
        fe = cfg.get("final_eval")
        if fe is None or not bool(fe.get("enabled", True)):
            return None
        from r2r_toolkit.training.scoring import final_scores

        scores = final_scores(run_dir, cfg)
        atomic_write_json(run_dir / "final_scores.json", scores)
        return scores

    def total_timesteps(self, algo: Any) -> int:
        """Env steps of a run of ``algo`` (the unit of its curve's ``timesteps``)."""
        return int(_function(self.steps_fn)(algo)) if self.steps_fn else int(algo.total_timesteps)

    def read_curve(self, run_dir: PathLike):
        """The run's evaluation curve (pandas DataFrame with ``timesteps``, ``eval_mean_reward``), or None."""
        import pandas as pd

        f = Path(run_dir) / self.curve_file
        if not f.is_file():
            return None
        return pd.read_csv(f).rename(columns=dict(self.curve_columns))


_SAC_MODEL = "r2r_toolkit.controllers.learned:resolve_checkpoint"

#: Stable-Baselines3 SAC on the centralised env (``algo=sac``, the paper's)
SB3SAC = Learner("r2r_toolkit.training.sac:validate_train", "r2r_toolkit.training.sac:train",
                 resume_fn="r2r_toolkit.training.checkpoint:resume_point", model_fn=_SAC_MODEL, controller="sac")
#: the batched SAC, E runs in lockstep (``algo=fast_sac``, ``algo=residual_sac``); a member's run
#: folder is ``<run dir>/<curriculum>_s<seed>``
FastSAC = Learner("r2r_toolkit.training.fast_sac.run:validate_fast_sac",
                  "r2r_toolkit.training.fast_sac.run:train_fast_sac",
                  resume_fn="r2r_toolkit.training.fast_sac.run:resume_point", model_fn=_SAC_MODEL, controller="sac",
                  curve_file="curve.csv", lockstep_fn="r2r_toolkit.training.fast_sac.run:lockstep_pays",
                  members_fn="r2r_toolkit.training.fast_sac.run:finalize_runs")
#: rsl-rl PPO on the batched torch line (``algo=ppo``); scored after training, by ``controller=ppo``
RslRlPPO = Learner("r2r_toolkit.training.ppo:validate_ppo", "r2r_toolkit.training.ppo:train_ppo",
                   resume_fn="r2r_toolkit.training.ppo:resume_point",
                   model_fn="r2r_toolkit.controllers.ppo_policy:resolve_policy", controller="ppo",
                   curve_file="eval_curve.csv", curve_columns=(("env_steps", "timesteps"), ("score", "eval_mean_reward")),
                   steps_fn="r2r_toolkit.training.ppo:total_env_steps", scores_in_train=False,
                   run_dir_from_hydra=True)


#: runs saved before ``_target_`` named their learner: their ``algo.name``
LEGACY_NAMES = {"sac": SB3SAC, "fast_sac": FastSAC, "ppo": RslRlPPO}

LEARNER_METHODS = ("validate", "train", "resume_point", "evaluation", "score")


def learner_for(algo: Any) -> Learner:
    """The learner an ``algo`` node names by ``_target_`` (``algo.name`` for older runs).

    Raises
    ------
    ConfigError
        One line: no such learner, or an object without the :class:`Learner` methods.
    """
    target = algo.get("_target_") if hasattr(algo, "get") else None
    if not target:
        name = str(algo.get("name", "sac")) if hasattr(algo, "get") else "sac"
        if name not in LEGACY_NAMES:
            raise ConfigError(f"algo.name={name!r}: no learner; conf/algo entries name theirs with _target_")
        return LEGACY_NAMES[name]
    import importlib

    module, _, name = str(target).rpartition(".")
    try:
        learner = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(f"algo._target_={target!r}: no such learner") from None
    missing = [m for m in LEARNER_METHODS if not callable(getattr(learner, m, None))]
    if missing:
        raise ConfigError(f"algo._target_={target!r}: not a learner (no {', '.join(missing)}); "
                          "make it a r2r_toolkit.training.learners.Learner")
    return learner

