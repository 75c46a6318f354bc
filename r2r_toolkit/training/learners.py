"""The learners ``r2r train`` can run, each chosen by the ``_target_`` of its ``conf/algo`` entry.

A learner is an object with ``validate(cfg)`` (one-line :class:`~r2r_toolkit.errors.ConfigError`
on a bad option, at composition) and ``train(cfg, run_dir)``; ``lockstep`` says whether several
seeds and curricula run in one process (``algo.seeds`` / ``algo.curricula``). A new learner is a
:class:`Learner` (or any object with those two methods) and a YAML naming it: nothing else
dispatches on names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from r2r_toolkit.errors import ConfigError


@dataclass(frozen=True)
class Learner:
    """A learner: where its validation and its training live, and whether it runs in lockstep.

    Parameters
    ----------
    validate_fn, train_fn : str
        ``"module:function"``; ``validate(cfg)`` raises a one-line ConfigError, ``train(cfg, run_dir)``
        trains (imported only when called, so choosing a learner loads nothing heavy).
    lockstep : bool
        Several seeds and curricula in one process (``algo.seeds`` / ``algo.curricula``).
    run_dir_from_hydra : bool
        ``train`` needs the run folder: the Hydra job's output dir when none is given.
    """

    validate_fn: str
    train_fn: str
    lockstep: bool = False
    run_dir_from_hydra: bool = False

    @staticmethod
    def _function(path: str):
        import importlib

        module, name = path.split(":")
        return getattr(importlib.import_module(module), name)

    def validate(self, cfg: Any) -> None:
        self._function(self.validate_fn)(cfg)

    def train(self, cfg: Any, run_dir: Optional[str] = None) -> dict:
        if run_dir is None and self.run_dir_from_hydra:
            from hydra.core.hydra_config import HydraConfig

            run_dir = HydraConfig.get().runtime.output_dir
        return self._function(self.train_fn)(cfg, run_dir)


#: Stable-Baselines3 SAC on the centralised env (``algo=sac``, the paper's)
SB3SAC = Learner("r2r_toolkit.training.sac:validate_train", "r2r_toolkit.training.sac:train")
#: the batched SAC, E runs in lockstep (``algo=fast_sac``, ``algo=residual_sac``)
FastSAC = Learner("r2r_toolkit.training.fast_sac.run:validate_fast_sac", "r2r_toolkit.training.fast_sac.run:train_fast_sac",
                  lockstep=True)
#: rsl-rl PPO on the batched torch line (``algo=ppo``)
RslRlPPO = Learner("r2r_toolkit.training.ppo:validate_ppo", "r2r_toolkit.training.ppo:train_ppo", run_dir_from_hydra=True)


#: runs saved before ``_target_`` named their learner: their ``algo.name``
LEGACY_NAMES = {"sac": SB3SAC, "fast_sac": FastSAC, "ppo": RslRlPPO}


def learner_for(algo: Any) -> Learner:
    """The learner an ``algo`` node names by ``_target_`` (``algo.name`` for older runs)."""
    target = algo.get("_target_") if hasattr(algo, "get") else None
    if not target:
        name = str(algo.get("name", "sac"))
        if name not in LEGACY_NAMES:
            raise ConfigError(f"algo.name={name!r}: no learner; conf/algo entries name theirs with _target_")
        return LEGACY_NAMES[name]
    import importlib

    module, _, name = str(target).rpartition(".")
    try:
        learner = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(f"algo._target_={target!r}: no such learner") from None
    if not all(callable(getattr(learner, m, None)) for m in ("validate", "train")):
        raise ConfigError(f"algo._target_={target!r}: a learner needs validate(cfg) and train(cfg, run_dir)")
    return learner
