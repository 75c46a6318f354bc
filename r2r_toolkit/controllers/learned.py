"""Trained policies behind the :class:`Controller` interface: SB3 SAC models and numpy actors.

``conf/controller/sac.yaml`` builds :func:`sac_policy`, which scores a run of any SAC learner:
an SB3 run dir (``best_model.zip``, ``last_model.zip``), a fast / residual SAC run folder
(``best_actor.npz``, ``last_actor.npz``), or a lockstep run dir holding one such member folder.
``controller.model=best|last`` picks the model (default best; a run without a best model scores
its last).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec

MODELS = ("best", "last")
#: model files of an SB3 run dir, by ``model``, in the order looked for (best: else the last)
SB3_MODELS = {"best": ("best_model.zip", "last_model.zip"), "last": ("last_model.zip",)}
#: numpy actors of a fast SAC run folder or an ``r2r export`` folder, by ``model``
NUMPY_ACTORS = {"best": ("best_actor.npz", "last_actor.npz", "export/actor.npz"), "last": ("last_actor.npz",)}
MODEL_NAMES = SB3_MODELS["best"]
ACTOR_NAMES = NUMPY_ACTORS["best"]
Layouts = tuple[dict[str, tuple[str, ...]], ...]


def check_model(model: str) -> str:
    """``controller.model``: ``best`` or ``last`` (one-line ConfigError otherwise)."""
    from r2r_toolkit.errors import ConfigError

    if str(model) not in MODELS:
        raise ConfigError(f"controller.model={model!r}: must be {' or '.join(MODELS)}")
    return str(model)


def _model_in(folder: Path, model: str, layouts: Layouts) -> Optional[Path]:
    """The first model file of ``folder`` for ``model``, over ``layouts`` in order (None: none)."""
    for layout in layouts:
        for name in layout[model]:
            if (folder / name).is_file():
                return folder / name
    return None


def lockstep_members(folder: Union[str, Path], model: str = "best",
                     layouts: Layouts = (SB3_MODELS, NUMPY_ACTORS)) -> list[Path]:
    """The member folders of a lockstep run dir: its sub-folders that hold a ``model`` model."""
    folder = Path(folder)
    return [d for d in sorted(folder.iterdir()) if d.is_dir() and _model_in(d, model, layouts) is not None]


def resolve_checkpoint(checkpoint: Union[str, Path, None], model: str = "best",
                       layouts: Layouts = (SB3_MODELS, NUMPY_ACTORS)) -> Path:
    """The model file that ``checkpoint`` names.

    Parameters
    ----------
    checkpoint : str or Path
        A model file (``.zip``, ``.npz``; ``.zip`` may be left off), a run dir, or a lockstep run
        dir: with one member folder, that member's model; with several, an error lists them.
    model : str
        ``best`` (a run dir's best model, else its last) or ``last``.
    layouts : tuple of dict
        The run-dir layouts looked for, in order (default: SB3's, then the numpy actors').

    Raises
    ------
    ConfigError
        One line naming the path when there is no model to load, or the members to choose from.
    """
    from r2r_toolkit.errors import ConfigError

    model = check_model(model)
    if checkpoint is None or str(checkpoint) in ("", "None", "null"):
        raise ConfigError("checkpoint=None: give checkpoint=<training run dir or model file>")
    p = Path(str(checkpoint)).expanduser()
    if p.is_dir():
        found = _model_in(p, model, layouts)
        if found is not None:
            return found
        members = lockstep_members(p, model, layouts)
        if len(members) == 1:
            return _model_in(members[0], model, layouts)
        if members:
            raise ConfigError(f"checkpoint={p}: a lockstep run of {len(members)} members; score one, "
                              f"checkpoint=<one of: {', '.join(str(m) for m in members)}>")
        names = sorted({n for layout in layouts for n in layout[model]}, key=lambda n: (n.startswith("export"), n))
        raise ConfigError(f"checkpoint={p}: no {model} model ({', '.join(names)}) here or in a member folder")
    if p.is_file():
        return p
    if p.with_suffix(".zip").is_file():
        return p.with_suffix(".zip")
    raise ConfigError(f"checkpoint={p}: no such file or run dir")


def sac_policy(plant: PlantParams, spec: TaskSpec, checkpoint: Optional[Union[str, Path]] = None,
               device: str = "cpu", model: str = "best") -> Controller:
    """``controller=sac``: the policy of a run of any SAC learner, loaded by its file's format.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    checkpoint : str or Path
        A run dir of ``algo=sac`` (SB3 ``.zip``), ``algo=fast_sac`` / ``algo=residual_sac`` (numpy
        ``.npz`` actors; a lockstep dir of one member scores that member), or a model file.
    device : str
        Torch device of an SB3 model (``cpu`` by default).
    model : str
        ``best`` or ``last`` (:func:`resolve_checkpoint`).
    """
    path = resolve_checkpoint(checkpoint, model)
    if path.suffix == ".npz":
        return NumpyPolicyController(plant, spec, path)
    return SB3PolicyController(plant, spec, path, device=device)


class SB3PolicyController(Controller):
    """The deterministic action (tanh of the actor's mean) of a saved SB3 SAC policy.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    checkpoint : str or Path
        A run dir (``model=best``: ``best_model.zip``, else ``last_model.zip``; ``model=last``:
        ``last_model.zip``) or a model ``.zip``.
    device : str
        Torch device for inference (``cpu`` by default).
    model : str
        ``best`` or ``last``: which model of a run dir.

    Notes
    -----
    Only the weights are read (:func:`r2r_toolkit.controllers.sb3_weights.load_policy`): the zip's
    pickled fields are ignored, so scoring a checkpoint from elsewhere runs none of its code.
    """

    name = "sac"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[Union[str, Path]] = None,
                 device: str = "cpu", model: str = "best") -> None:
        super().__init__(plant, spec)
        from r2r_toolkit.controllers.sb3_weights import load_policy

        self.path = resolve_checkpoint(checkpoint, model, layouts=(SB3_MODELS,))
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


class NumpyPolicyController(Controller):
    """A deterministic actor saved as numpy weights (``actor.npz``), run without torch.

    Scores policies of ``algo=fast_sac`` / ``algo=residual_sac`` (``best_actor.npz``,
    ``last_actor.npz`` in each run folder) and of ``r2r export`` (``export/actor.npz``) through
    the same harness as every controller.

    Parameters
    ----------
    plant : PlantParams
    spec : TaskSpec
    checkpoint : str or Path
        An ``.npz`` file, a run folder (``model=best``: the first of ``best_actor.npz``,
        ``last_actor.npz``, ``export/actor.npz``; ``model=last``: ``last_actor.npz``), or a
        lockstep run dir of one member folder.
    model : str
        ``best`` or ``last``.

    Notes
    -----
    An actor trained with ``algo.base=lqr`` is a residual on the tuned LQR: the controller acts
    ``clip(a_LQR + a_actor, -1, 1)``, the LQR rebuilt from the settings the actor carries on the
    plant given here (:mod:`r2r_toolkit.controllers.residual_base`).
    """

    name = "sac"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[Union[str, Path]] = None,
                 model: str = "best") -> None:
        super().__init__(plant, spec)
        from r2r_toolkit.controllers.numpy_actor import NumpyActor
        from r2r_toolkit.errors import ConfigError

        p = resolve_checkpoint(checkpoint, model, layouts=(NUMPY_ACTORS,))
        self.path = p
        self.actor = NumpyActor.load(p)
        expected = 7 * self.n + 1
        if self.actor.W[0].shape[0] != expected:
            raise ConfigError(f"checkpoint={p}: actor observes {self.actor.W[0].shape[0]} features, plant with "
                              f"{self.n} sections gives {expected}")
        from r2r_toolkit.controllers.residual_base import base_from_arrays

        try:
            self.base = base_from_arrays(self.actor.base_arrays, plant, spec)
        except ValueError as err:
            raise ConfigError(f"checkpoint={p}: {err}") from None

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = np.asarray(self.actor(np.asarray(obs, dtype=np.float32).reshape(-1)), dtype=np.float64).reshape(self.n)
        return a if self.base is None else self.base.combine(obs, a)
