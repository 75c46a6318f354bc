"""r2r-toolkit: multi-section roll-to-roll web-tension control, simulation to deployment.

``import r2r_toolkit`` registers the Gymnasium id ``R2R-v0`` (the paper's three-section line,
centralised) and exposes the PettingZoo factories :func:`parallel_env` and :func:`env`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

__version__ = "0.1.0"

ENV_ID = "R2R-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="r2r_toolkit.envs.centralised:CentralisedR2REnv",
        max_episode_steps=500,
    )


def parallel_env(**kwargs: Any):
    """The per-roller PettingZoo ``ParallelEnv`` (see :class:`r2r_toolkit.envs.parallel.R2RParallelEnv`)."""
    from r2r_toolkit.envs.parallel import R2RParallelEnv

    return R2RParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The same env in PettingZoo's AEC form (``parallel_to_aec``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(**kwargs))


__all__ = ["ENV_ID", "__version__", "env", "parallel_env"]
