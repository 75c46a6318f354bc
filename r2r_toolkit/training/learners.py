"""The learners ``r2r train`` can run, each chosen by the ``_target_`` of its ``conf/algo`` entry.

A learner is a class with ``validate(cfg)`` (one-line :class:`~r2r_toolkit.errors.ConfigError`
on a bad option, at composition) and ``train(cfg, run_dir)``; ``lockstep`` says whether several
seeds and curricula run in one process (``algo.seeds`` / ``algo.curricula``). A new learner is a
new class and a YAML naming it: nothing else dispatches on names.
"""

from __future__ import annotations

from typing import Any, Optional

from r2r_toolkit.errors import ConfigError


class SB3SAC:
    """Stable-Baselines3 SAC on the centralised env (``algo=sac``, the paper's)."""

    lockstep = False

    @staticmethod
    def validate(cfg: Any) -> None:
        from r2r_toolkit.training.sac import validate_train

        validate_train(cfg)

    @staticmethod
    def train(cfg: Any, run_dir: Optional[str] = None) -> dict:
        from r2r_toolkit.training.sac import train

        return train(cfg, run_dir)


class FastSAC:
    """The batched SAC, E runs in lockstep (``algo=fast_sac``, ``algo=residual_sac``)."""

    lockstep = True

    @staticmethod
    def validate(cfg: Any) -> None:
        from r2r_toolkit.training.fast_sac.run import validate_fast_sac

        validate_fast_sac(cfg)

    @staticmethod
    def train(cfg: Any, run_dir: Optional[str] = None) -> dict:
        from r2r_toolkit.training.fast_sac.run import train_fast_sac

        return train_fast_sac(cfg, run_dir)


class RslRlPPO:
    """rsl-rl PPO on the batched torch line (``algo=ppo``)."""

    lockstep = False

    @staticmethod
    def validate(cfg: Any) -> None:
        from r2r_toolkit.training.ppo import validate_ppo

        validate_ppo(cfg)

    @staticmethod
    def train(cfg: Any, run_dir: Optional[str] = None) -> dict:
        from hydra.core.hydra_config import HydraConfig

        from r2r_toolkit.training.ppo import train_ppo

        return train_ppo(cfg, run_dir or HydraConfig.get().runtime.output_dir)


#: runs saved before ``_target_`` named their learner: their ``algo.name``
LEGACY_NAMES = {"sac": SB3SAC, "fast_sac": FastSAC, "ppo": RslRlPPO}


def learner_for(algo: Any) -> type:
    """The learner class an ``algo`` node names by ``_target_`` (``algo.name`` for older runs)."""
    target = algo.get("_target_") if hasattr(algo, "get") else None
    if not target:
        name = str(algo.get("name", "sac"))
        if name not in LEGACY_NAMES:
            raise ConfigError(f"algo.name={name!r}: no learner; conf/algo entries name theirs with _target_")
        return LEGACY_NAMES[name]
    from hydra.utils import get_class

    try:
        cls = get_class(str(target))
    except Exception:
        raise ConfigError(f"algo._target_={target!r}: no such learner class") from None
    if not all(callable(getattr(cls, m, None)) for m in ("validate", "train")):
        raise ConfigError(f"algo._target_={target!r}: a learner needs validate(cfg) and train(cfg, run_dir)")
    return cls
