"""A trained Stable-Baselines3 policy behind the :class:`Controller` interface."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec

MODEL_NAMES = ("best_model.zip", "last_model.zip")


def resolve_checkpoint(checkpoint: Union[str, Path, None]) -> Path:
    """The model file of ``checkpoint``: a ``.zip``, or a run dir (its best model, else its last).

    Raises
    ------
    ConfigError
        One line naming the path when there is no model to load.
    """
    from r2r_toolkit.errors import ConfigError

    if checkpoint is None or str(checkpoint) in ("", "None", "null"):
        raise ConfigError("checkpoint=None: give checkpoint=<training run dir or model .zip>")
    p = Path(str(checkpoint)).expanduser()
    if p.is_dir():
        for name in MODEL_NAMES:
            if (p / name).is_file():
                return p / name
        raise ConfigError(f"checkpoint={p}: no {' or '.join(MODEL_NAMES)} in this folder")
    if p.is_file():
        return p
    if p.with_suffix(".zip").is_file():
        return p.with_suffix(".zip")
    raise ConfigError(f"checkpoint={p}: no such file or run dir")


class SB3PolicyController(Controller):
    """The deterministic action (tanh of the actor's mean) of a saved SB3 SAC policy.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    checkpoint : str or Path
        A run dir (scores ``best_model.zip``, else ``last_model.zip``) or a model ``.zip``.
    device : str
        Torch device for inference (``cpu`` by default).

    Notes
    -----
    Only the weights are read (:func:`r2r_toolkit.controllers.sb3_weights.load_policy`): the zip's
    pickled fields are ignored, so scoring a checkpoint from elsewhere runs none of its code.
    """

    name = "sac"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[Union[str, Path]] = None,
                 device: str = "cpu") -> None:
        super().__init__(plant, spec)
        from r2r_toolkit.controllers.sb3_weights import load_policy

        self.path = resolve_checkpoint(checkpoint)
        self.model = load_policy(self.path, device=device)
        expected = 7 * self.n + 1
        got = self.model.observation_space.shape
        if got != (expected,):
            from r2r_toolkit.errors import ConfigError

            raise ConfigError(f"checkpoint={self.path}: policy observes {got}, plant with "
                              f"{self.n} sections gives ({expected},)")

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32).reshape(-1), deterministic=True)
        return np.asarray(action, dtype=np.float64).reshape(self.n)


ACTOR_NAMES = ("best_actor.npz", "last_actor.npz", "export/actor.npz")


class NumpyPolicyController(Controller):
    """A deterministic actor saved as numpy weights (``actor.npz``), run without torch.

    Scores policies of ``algo=fast_sac`` (``best_actor.npz`` in each run folder) and of
    ``r2r export`` (``export/actor.npz``) through the same harness as every controller.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    checkpoint : str or Path
        An ``.npz`` file, or a folder holding one of ``best_actor.npz``, ``last_actor.npz``,
        ``export/actor.npz`` (first found).
    """

    name = "sac"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[Union[str, Path]] = None) -> None:
        super().__init__(plant, spec)
        from r2r_toolkit.controllers.numpy_actor import NumpyActor
        from r2r_toolkit.errors import ConfigError

        p = Path(str(checkpoint)).expanduser() if checkpoint is not None else None
        if p is not None and p.is_dir():
            p = next((p / n for n in ACTOR_NAMES if (p / n).is_file()), None) or p
        if p is None or not p.is_file():
            raise ConfigError(f"checkpoint={checkpoint}: no actor .npz (looked for {', '.join(ACTOR_NAMES)})")
        self.path = p
        self.actor = NumpyActor.load(p)
        expected = 7 * self.n + 1
        if self.actor.W[0].shape[0] != expected:
            raise ConfigError(f"checkpoint={p}: actor observes {self.actor.W[0].shape[0]} features, plant with "
                              f"{self.n} sections gives {expected}")

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.actor(np.asarray(obs, dtype=np.float32).reshape(-1)), dtype=np.float64).reshape(self.n)
