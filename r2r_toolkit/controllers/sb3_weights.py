"""An SB3 SAC policy rebuilt from a saved ``.zip`` without unpickling anything.

An SB3 zip holds ``data`` (JSON; some fields are base64 cloudpickle, marked ``:serialized:``)
and ``policy.pth`` (a torch state dict). ``SAC.load`` unpickles the ``:serialized:`` fields, so
a crafted zip runs code. Here only the JSON-readable parts of ``data`` are read (the spaces'
shapes and bounds, ``net_arch`` and the name of the activation; every ``:serialized:`` field is
ignored) and ``policy.pth`` is read with ``torch.load(weights_only=True)``; a ``SACPolicy`` of
that shape is built and the weights loaded into it strictly. Evaluation and export use this;
only resuming one's own SB3 run calls ``SAC.load`` (it needs the optimisers and the counters).
"""

from __future__ import annotations

import io
import json
import os
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any, Union

import numpy as np

from r2r_toolkit.errors import CheckpointError

PathLike = Union[str, os.PathLike]
ACTIVATIONS = {"ELU": "elu", "ReLU": "relu", "Tanh": "tanh"}
POLICY_MODULE = "stable_baselines3.sac.policies"
MAX_ENTRY_BYTES = 1 << 30  # refuse a zip entry claiming more than 1 GiB (a zip bomb)


def _entry(z: zipfile.ZipFile, name: str, path: Path) -> bytes:
    try:
        info = z.getinfo(name)
    except KeyError:
        raise CheckpointError(f"checkpoint={path}: no {name!r} entry (not an SB3 model zip)") from None
    if info.file_size > MAX_ENTRY_BYTES:
        raise CheckpointError(f"checkpoint={path}: entry {name!r} of {info.file_size} bytes is too large")
    try:
        return z.read(name)
    except (zipfile.BadZipFile, EOFError, OSError, zipfile.LargeZipFile, ValueError) as err:
        raise CheckpointError(f"checkpoint={path}: entry {name!r} unreadable ({err})") from None


def _floats(text: Any, n: int, what: str, path: Path) -> np.ndarray:
    """The ``n`` floats of a numpy repr such as ``'[-1. -1. -1.]'`` (SB3 stores the bounds so)."""
    if not isinstance(text, str) or "..." in text:
        raise CheckpointError(f"checkpoint={path}: {what} bounds not readable from the zip's JSON")
    parts = re.sub(r"[\[\]\n,]", " ", text).split()
    try:
        vals = np.array([float(p) for p in parts], dtype=np.float32)
    except ValueError:
        raise CheckpointError(f"checkpoint={path}: {what} bounds {text[:40]!r} are not numbers") from None
    if vals.shape != (n,):
        raise CheckpointError(f"checkpoint={path}: {what} bounds have {vals.size} values, shape needs {n}")
    return vals


def _shape(space: Any, what: str, path: Path) -> int:
    shape = space.get("_shape") if isinstance(space, dict) else None
    if not (isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and shape[0] >= 1):
        raise CheckpointError(f"checkpoint={path}: {what} shape {shape!r}: expected one positive dimension (a Box)")
    if "gymnasium.spaces.box.Box" not in str(space.get(":type:", "")):
        raise CheckpointError(f"checkpoint={path}: {what} is {space.get(':type:')!r}, expected a gymnasium Box")
    return shape[0]


def read_zip(path: PathLike, device: str = "cpu") -> tuple[dict, dict]:
    """``(data, state_dict)`` of an SB3 zip: ``data``'s JSON and ``policy.pth`` (weights only).

    Raises
    ------
    CheckpointError
        Not a zip, truncated, no ``data``/``policy.pth``, ``data`` not JSON, or ``policy.pth``
        holding anything but tensors (a pickle payload is refused, not run).
    """
    import torch

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            raw, pth = _entry(z, "data", path), _entry(z, "policy.pth", path)
    except (zipfile.BadZipFile, EOFError, OSError) as err:
        raise CheckpointError(f"checkpoint={path}: not a readable zip ({err})") from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"checkpoint={path}: its 'data' entry is not JSON ({err})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"checkpoint={path}: its 'data' entry is not a JSON object")
    try:
        sd = torch.load(io.BytesIO(pth), map_location=device, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, AttributeError, TypeError) as err:
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"checkpoint={path}: policy.pth is not a plain weights file ({msg[:160]})") from None
    if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise CheckpointError(f"checkpoint={path}: policy.pth is not a state dict of tensors")
    return data, sd


def policy_spec(data: dict, path: PathLike) -> dict[str, Any]:
    """Shapes, bounds, hidden widths and activation of the policy from ``data``'s JSON fields."""
    path = Path(path)
    cls = data.get("policy_class")
    if not isinstance(cls, dict) or cls.get("__module__") != POLICY_MODULE:
        raise CheckpointError(f"checkpoint={path}: not an SB3 SAC policy (policy_class "
                              f"{cls.get('__module__') if isinstance(cls, dict) else cls!r})")
    n_obs = _shape(data.get("observation_space"), "observation_space", path)
    n_act = _shape(data.get("action_space"), "action_space", path)
    act = data["action_space"]
    low, high = _floats(act.get("low"), n_act, "action_space", path), _floats(act.get("high"), n_act, "action_space", path)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
        raise CheckpointError(f"checkpoint={path}: action bounds must be finite with low < high")
    kw = data.get("policy_kwargs") or {}
    arch = kw.get("net_arch") if isinstance(kw, dict) else None
    if isinstance(arch, dict):
        arch = arch.get("pi")
    if not (isinstance(arch, list) and arch and all(isinstance(h, int) and h >= 1 for h in arch)):
        raise CheckpointError(f"checkpoint={path}: policy_kwargs.net_arch {arch!r} not readable")
    m = re.fullmatch(r"<class 'torch\.nn\.modules\.activation\.(\w+)'>", str(kw.get("activation_fn", "")))
    if m is None or m.group(1) not in ACTIVATIONS:
        raise CheckpointError(f"checkpoint={path}: activation {kw.get('activation_fn')!r}: supported "
                              f"{', '.join(ACTIVATIONS)}")
    if kw.get("use_sde") or data.get("use_sde"):
        raise CheckpointError(f"checkpoint={path}: gSDE policies are not supported")
    return {"n_obs": n_obs, "n_act": n_act, "low": low, "high": high, "net_arch": [int(h) for h in arch],
            "activation": ACTIVATIONS[m.group(1)]}


def load_policy(path: PathLike, device: str = "cpu"):
    """The SB3 ``SACPolicy`` of a model zip, weights loaded, in evaluation mode (nothing unpickled)."""
    import gymnasium as gym
    from stable_baselines3.sac.policies import SACPolicy

    from r2r_toolkit.controllers.networks import policy_kwargs

    data, sd = read_zip(path, device)
    spec = policy_spec(data, path)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (spec["n_obs"],), np.float32)
    act_space = gym.spaces.Box(spec["low"], spec["high"], dtype=np.float32)
    policy = SACPolicy(obs_space, act_space, lambda _: 0.0, **policy_kwargs(spec["net_arch"], spec["activation"]))
    try:
        policy.load_state_dict(sd, strict=True)
    except RuntimeError as err:
        raise CheckpointError(f"checkpoint={path}: weights do not fit net_arch={spec['net_arch']} "
                              f"({str(err).splitlines()[0][:160]})") from None
    policy.to(device)
    policy.set_training_mode(False)
    return policy
