"""A trained multi-agent policy behind the :class:`Controller` interface: each roller acts on its own
local observation (decentralised execution), from the plain ``.npz`` a multi-agent run writes.

A shared policy (``groups`` = 1) is one network applied to every roller, so it runs on a line of
any length; a per-agent one (``groups`` = N) only on a line of its N rollers. A policy trained with
``algo.base=pi`` is a residual on each roller's decentralised PI loop (its gains in the file's
``meta``): the controller runs the PI beside the network, both on the roller's own measurements.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.controllers.obs_transform import ObservationTransform
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import LOCAL_OBS_SIZE, TaskSpec, local_observation

PathLike = Union[str, Path]
POLICY_FORMAT = "r2r_marl_policy/1"
#: the policy file of a multi-agent run dir, by ``model``
POLICY_FILES = {"best": "best_policy.npz", "last": "last_policy.npz"}
#: local-observation features that are tracking errors: tension errors of spans i-1, i, i+1; velocity error
TENSION_ERRORS, VELOCITY_ERROR = (3, 4, 5), 9
#: the tensions of spans i-1, i, i+1, the roller's velocity, and its previous filtered action
TENSIONS, VELOCITY, PREV_ACTION = (0, 1, 2), 6, 10


#: the anchor as feature copies and zeros: own tension := its reference, velocity := its reference,
#: the errors and the previous action := 0 (see :func:`local_anchor`)
ANCHOR_COPY, ANCHOR_ZERO = ((7, 1), (8, 6)), (*TENSION_ERRORS, VELOCITY_ERROR, PREV_ACTION)


def local_anchor(local, error_gain: float = 1.0):
    """Local observations (..., 12) put on their reference: the roller's own tension and velocity
    set to their references, the three tension errors, the velocity error and the previous action
    zeroed; the neighbours' tensions, references and progress kept. Numpy arrays or torch tensors.

    An anchored actor outputs ``m(o) - m(anchor(o))``: exactly zero residual (the feed-forward,
    which holds the equilibrium) whenever the roller's spans are on their references with no
    residual in the filter, since then ``anchor(o) = o``. ``error_gain`` is kept for the file
    format (the anchor does not depend on it).
    """
    y = local.copy() if isinstance(local, np.ndarray) else local.clone()
    for src, dst in ANCHOR_COPY:
        y[..., dst] = local[..., src]
    y[..., list(ANCHOR_ZERO)] = 0.0
    return y


def anchor_matrix(error_gain: float) -> np.ndarray:
    """:func:`local_anchor` as the (12, 12) matrix ``A`` with ``anchor(o) = o @ A`` (it is linear)."""
    return local_anchor(np.eye(LOCAL_OBS_SIZE, dtype=np.float32), error_gain)


_ACT = {"tanh": np.tanh, "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0))), "relu": lambda x: np.maximum(x, 0)}


class MARLPolicyError(ConfigError):
    """A multi-agent policy file is malformed or does not fit the line (one line)."""


def model_file(checkpoint: Any, model: str = "best", field: str = "controller.model") -> Path:
    """The policy file of a run dir (``best`` / ``last``), or ``checkpoint`` itself when it is one
    (``field``: how an error names the ``model`` option).

    Raises
    ------
    ConfigError
        One line: no checkpoint given, an unknown ``model``, or no such file.
    """
    if str(model) not in POLICY_FILES:
        raise ConfigError(f"{field}={model!r}: must be {' or '.join(POLICY_FILES)}")
    if checkpoint is None or str(checkpoint) in ("", "None", "null"):
        raise ConfigError("checkpoint=None: give checkpoint=<multi-agent run dir or its .npz policy>")
    p = Path(str(checkpoint)).expanduser()
    p = p / POLICY_FILES[str(model)] if p.is_dir() else p
    if not p.is_file():
        raise ConfigError(f"checkpoint={str(p)!r}: no such file (train with algo=mappo, ippo, isac or masac first)")
    return p


class PerRollerPolicy:
    """The deterministic per-roller policy of a ``.npz`` (numpy only, read without pickle).

    Parameters
    ----------
    path : str or Path
        A ``best_policy.npz`` / ``last_policy.npz`` of a multi-agent run.
    """

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        try:
            with np.load(self.path, allow_pickle=False) as d:
                arrays = {k: d[k] for k in d.files}
        except (OSError, ValueError) as err:
            raise MARLPolicyError(f"checkpoint={str(self.path)!r}: not a policy file ({str(err).splitlines()[0][:120]})") from None
        if str(arrays.get("format", "")) != POLICY_FORMAT:
            raise MARLPolicyError(f"checkpoint={str(self.path)!r}: not a multi-agent policy ({POLICY_FORMAT})")
        self.activation, self.squash = str(arrays["activation"]), str(arrays["squash"])
        if self.activation not in _ACT or self.squash not in ("tanh", "clip"):
            raise MARLPolicyError(f"checkpoint={str(self.path)!r}: activation {self.activation!r} / squash {self.squash!r} unknown")
        self.groups = int(arrays["groups"])
        n_layers = int(arrays["n_layers"])
        self.layers = [(arrays[f"W{i}"].astype(np.float32), arrays[f"b{i}"].astype(np.float32)) for i in range(n_layers)]
        if self.layers[0][0].shape[1] != LOCAL_OBS_SIZE or self.layers[-1][0].shape[2] != 1:
            raise MARLPolicyError(f"checkpoint={str(self.path)!r}: expects {self.layers[0][0].shape[1]} features per "
                                  f"roller, the local observation has {LOCAL_OBS_SIZE}")
        self.transform = ObservationTransform.from_arrays(arrays)
        gain = float(arrays["anchor_gain"]) if "anchor_gain" in arrays else float("nan")
        self.anchor_gain = gain if np.isfinite(gain) else None
        self.meta: dict[str, Any] = json.loads(str(arrays["meta"]))

    def __call__(self, local: np.ndarray) -> np.ndarray:
        """Actions (..., N) in [-1, 1] of local observations (..., N, 12)."""
        local = np.asarray(local, np.float32)
        a = self._head(local)
        if self.anchor_gain is not None:
            a = a - self._head(local_anchor(local, self.anchor_gain))
        return np.tanh(a) if self.squash == "tanh" else np.clip(a, -1.0, 1.0)

    def _head(self, x: np.ndarray) -> np.ndarray:
        if self.transform is not None:
            x = self.transform(x)
        for i, (w, b) in enumerate(self.layers):
            x = x @ w[0] + b[0] if self.groups == 1 else np.einsum("...ni,nio->...no", x, w) + b
            if i < len(self.layers) - 1:
                x = _ACT[self.activation](x)
        return x[..., 0]


class MARLController(Controller):
    """A multi-agent run's per-roller policy: roller i's action from roller i's local observation.

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    checkpoint : str or Path
        A multi-agent run folder or one of its ``.npz`` policies (``conf/controller/marl.yaml``
        passes ``${checkpoint}``: ``r2r eval controller=marl checkpoint=<run dir>``).
    model : str
        ``best`` (chosen on the selection episodes) or ``last``.
    """

    name = "marl"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[PathLike] = None,
                 model: str = "best") -> None:
        super().__init__(plant, spec)
        self.policy = PerRollerPolicy(model_file(checkpoint, model))
        if self.policy.groups not in (1, self.n):
            raise MARLPolicyError(f"plant.n_sections={self.n}: this per-agent policy has {self.policy.groups} "
                                  "rollers' networks (only a shared policy runs on another line length)")
        self.base = None
        if self.policy.meta.get("base", "feedforward") == "pi":  # a residual on each roller's PI loop
            from r2r_toolkit.controllers.pi import PIController

            g = self.policy.meta["pi"]
            self.base = PIController(plant, spec, kp=g["kp"], ki=g["ki"], kv=g["kv"], anti_windup=g["anti_windup"])

    def reset(self) -> None:
        if self.base is not None:
            self.base.reset()

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, np.float32).reshape(1, -1)
        a = self.policy(local_observation(o, self.n)[0]).astype(np.float64)
        if self.base is not None:
            a = np.clip(self.base.act(np.asarray(obs)) + a, -1.0, 1.0)
        return a
