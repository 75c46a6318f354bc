"""A trained rsl-rl PPO actor behind the :class:`Controller` interface, loaded from plain weights.

``policy.pt`` holds plain tensors (read with ``torch.load(weights_only=True)``, which runs no
code) and ``policy.json`` the architecture; :class:`PlainActor` rebuilds the network from them.
Training writes both (:func:`r2r_toolkit.training.ppo.export_policy`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional, Union

import numpy as np
import torch

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec, local_observation

PathLike = Union[str, Path]
POLICY_FILE, POLICY_META = "policy.pt", "policy.json"
#: the policy file of a PPO run dir, by ``model``: the kept (best-validation) iterate, or the last
POLICY_FILES = {"best": POLICY_FILE, "last": "policy_last.pt"}


class PPOConfigError(ConfigError):
    """A PPO option is not allowed (one line naming field and value)."""


ACTIVATIONS = ("ELU", "SELU", "ReLU", "CELU", "LeakyReLU", "Tanh", "Sigmoid", "Softplus", "GELU", "SiLU", "Mish",
               "Identity")
POLICY_FORMAT = "state_dict"


def load_weights_only(path: Path, map_location: Optional[str] = "cpu") -> dict:
    """A torch checkpoint read with ``weights_only=True``: tensors and plain containers, no code.

    Raises
    ------
    PPOConfigError
        The file is unreadable or holds anything ``weights_only`` refuses (a pickle payload).
    """
    import pickle
    import warnings

    try:
        with warnings.catch_warnings():  # torch warns about the pickle protocol of foreign files
            warnings.simplefilter("ignore", UserWarning)
            d = torch.load(path, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError, AttributeError, TypeError) as err:
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise PPOConfigError(f"checkpoint {path}: not a plain weights file ({msg[:160]})") from None
    if not isinstance(d, dict):
        raise PPOConfigError(f"checkpoint {path}: expected a dict, got {type(d).__name__}")
    return d


def resolve_policy(checkpoint: Optional[PathLike], model: str = "best") -> Path:
    """The policy file of ``checkpoint``: a ``.pt`` itself, or a PPO run dir's ``model`` policy.

    Parameters
    ----------
    checkpoint : str or Path
        A PPO run dir or one of its policy files.
    model : str
        ``best``: ``policy.pt`` (the best-validation iterate with ``algo.keep_best``, else the
        last); ``last``: ``policy_last.pt``.

    Raises
    ------
    ConfigError
        One line: no checkpoint, an unknown ``model``, or no such file.
    """
    if str(model) not in POLICY_FILES:
        raise ConfigError(f"controller.model={model!r}: must be {' or '.join(POLICY_FILES)}")
    if checkpoint is None or str(checkpoint) in ("", "None", "null"):
        raise ConfigError("checkpoint=None: give checkpoint=<PPO run dir or its policy.pt>")
    p = Path(str(checkpoint)).expanduser()
    p = p / POLICY_FILES[str(model)] if p.is_dir() else p
    if not p.is_file():
        raise ConfigError(f"checkpoint={str(p)!r}: no such file (train with algo=ppo first)")
    return p


class PlainActor(torch.nn.Module):
    """The deterministic actor rebuilt from plain data: (x - mean) / (std + eps), then the MLP.

    The architecture comes from ``policy.json`` (layer kinds and activation names from a fixed
    list) and the tensors from a weights-only ``policy.pt``, so loading a policy runs no code
    from the file.
    """

    def __init__(self, layers: list, normaliser: Optional[dict], weights: dict) -> None:
        super().__init__()
        mods: list = []
        for i, layer in enumerate(layers):
            kind = layer.get("type") if isinstance(layer, dict) else None
            if kind == "linear":
                w, bias = weights.get(f"mlp.{i}.weight"), weights.get(f"mlp.{i}.bias")
                if not isinstance(w, torch.Tensor) or w.ndim != 2 or not isinstance(bias, torch.Tensor) \
                        or bias.shape != (w.shape[0],):
                    raise PPOConfigError(f"policy: layer {i} weights missing or of the wrong shape")
                lin = torch.nn.Linear(w.shape[1], w.shape[0])
                lin.weight.data.copy_(w.float())
                lin.bias.data.copy_(bias.float())
                mods.append(lin)
            elif kind == "activation" and layer.get("name") in ACTIVATIONS:
                mods.append(getattr(torch.nn, layer["name"])())
            else:
                raise PPOConfigError(f"policy.json: layer {i} = {layer!r} is not a linear layer or a known activation")
        self.mlp = torch.nn.Sequential(*mods)
        self.normalise = normaliser is not None
        if self.normalise:
            mean, std = weights.get("obs_normalizer.mean"), weights.get("obs_normalizer.std")
            if not isinstance(mean, torch.Tensor) or not isinstance(std, torch.Tensor) or mean.shape != std.shape:
                raise PPOConfigError("policy: observation normaliser mean/std missing or of different shapes")
            self.register_buffer("mean", mean.float().reshape(1, -1))
            self.register_buffer("std", std.float().reshape(1, -1))
            self.eps = float(normaliser["eps"])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.normalise:
            x = (x - self.mean) / (self.std + self.eps)
        return self.mlp(x)



class PPOPolicyController(Controller):
    """A trained rsl-rl actor (weights-only export) behind the :class:`Controller` interface.

    Parameters
    ----------
    plant, spec
        As for every :class:`Controller`.
    checkpoint : str or Path
        A PPO run folder or one of its policy files (:func:`resolve_policy`); its ``.json``
        (``policy.json`` for ``policy.pt``, else ``policy.json`` beside it) names the view. A
        per-roller policy applies one shared network to each roller's local observation, so it
        runs on a line of any length. ``conf/controller/ppo.yaml`` passes ``${checkpoint}``:
        ``r2r eval controller=ppo checkpoint=<run dir>``.
    model : str
        ``best`` (``policy.pt``) or ``last`` (``policy_last.pt``) of a run folder.

    Notes
    -----
    ``policy.pt`` holds plain tensors (read with ``torch.load(weights_only=True)``, which runs
    no code) and ``policy.json`` the architecture: rsl-rl's ``as_jit()`` actor, i.e. its
    empirical observation normaliser (when ``obs_normalization`` is on) followed by the MLP
    and the Gaussian mean, rebuilt as :class:`PlainActor`, so the action is exactly the
    runner's inference policy (``tests/test_ppo.py`` checks this), clipped to [-1, 1] as the
    env clips. Exports of older versions (TorchScript, which would run the file's code) are
    refused with a one-line error.
    """

    name = "ppo"

    def __init__(self, plant: PlantParams, spec: TaskSpec, checkpoint: Optional[PathLike] = None,
                 model: str = "best") -> None:
        super().__init__(plant, spec)
        p = self.path = resolve_policy(checkpoint, model)
        meta = p.with_suffix(".json") if p.with_suffix(".json").is_file() else p.with_name(POLICY_META)
        if not meta.is_file():
            raise FileNotFoundError(f"checkpoint={str(p)!r}: no {POLICY_META} beside it (not a PPO export)")
        try:
            self.meta = json.loads(meta.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise PPOConfigError(f"checkpoint={str(p)!r}: {POLICY_META} is not JSON ({err})") from None
        if not isinstance(self.meta, dict):
            raise PPOConfigError(f"checkpoint={str(p)!r}: {POLICY_META} is not a JSON object")
        fmt = self.meta.get("format")
        if fmt != POLICY_FORMAT:
            raise PPOConfigError(f"checkpoint={str(p)!r}: old policy format {fmt!r} (TorchScript runs code on load); "
                                 "retrain, or export the actor weights again with this version")
        self.view = self.meta["view"]
        if self.view == "centralised" and self.meta["n_sections"] != self.n:
            raise ValueError(f"plant.n_sections={self.n}: this centralised policy was trained for "
                             f"{self.meta['n_sections']} sections")
        weights = load_weights_only(p)
        self.policy = PlainActor(self.meta.get("layers") or [], self.meta.get("normaliser"), weights).eval()

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        x = local_observation(o, self.n)[0] if self.view == "per_roller" else o
        with torch.inference_mode():
            a = self.policy(torch.as_tensor(x)).numpy().reshape(self.n)
        return np.clip(a.astype(np.float64), -1.0, 1.0)
