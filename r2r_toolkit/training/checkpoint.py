"""Atomic checkpoints of a training run, and resuming from them.

A checkpoint is a folder ``<run dir>/checkpoints/step_<timesteps>/`` holding

- ``model.zip``: the SB3 model (networks, optimisers, temperature, timestep counter);
- ``replay_buffer.npz``: the filled part of the replay buffer (position and full flag too);
- ``state.npz``: curriculum phase and switches, best eval reward, learning curve so far, wall
  time, and the RNG states (python, numpy, torch, every env, the action space), as JSON plus
  arrays (:mod:`r2r_toolkit.training.safe_state`: loading it runs no code).

Each file is written to a temporary name in the same folder and moved into place with
``os.replace``; the checkpoint counts only once ``checkpoints/latest.json`` (written the same way)
names it, so a run killed at any moment leaves the previous checkpoint intact. The folder that
``latest.json`` names must resolve inside ``checkpoints/``.

``model.zip`` is read back only to resume the run (``SB3 SAC.load``, which unpickles parts of the
zip): resuming trusts the run dir as one's own. Evaluation and export read only its weights
(:mod:`r2r_toolkit.controllers.sb3_weights`).
"""

from __future__ import annotations

import io
import json
import os
import random
import shutil
import tempfile
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from r2r_toolkit.training.safe_state import CheckpointError, dumps_state, inside, read_json
from r2r_toolkit.training.safe_state import load_state as _load_tree

PathLike = Union[str, os.PathLike]
STATE_FILE = "state.npz"
BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


# ---------------------------------------------------------------------------- atomic files
def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: PathLike, text: str) -> Path:
    """Atomically write a text file (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: PathLike, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_save_model(model, path: PathLike) -> Path:
    """Save an SB3 model to ``path`` (a .zip) atomically."""
    buf = io.BytesIO()
    model.save(buf)
    return atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------- replay buffer
def save_replay_buffer(buffer, path: PathLike) -> Path:
    """Save the filled part of an SB3 ``ReplayBuffer`` as ``.npz`` (atomically)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {k: getattr(buffer, k)[:n] for k in BUFFER_FIELDS if getattr(buffer, k, None) is not None}
    arrays["pos"] = np.asarray(buffer.pos)
    arrays["full"] = np.asarray(buffer.full)
    bio = io.BytesIO()
    np.savez(bio, **arrays)
    return atomic_write_bytes(path, bio.getvalue())


def load_replay_buffer(buffer, path: PathLike) -> int:
    """Fill an SB3 ``ReplayBuffer`` (same size and spaces) from :func:`save_replay_buffer`; return its size."""
    with np.load(path) as data:
        pos, full = int(data["pos"]), bool(data["full"])
        for k in BUFFER_FIELDS:
            if k in data.files and getattr(buffer, k, None) is not None:
                arr = data[k]
                if len(arr) > buffer.buffer_size:
                    raise ValueError(f"replay buffer {path}: {len(arr)} transitions exceed buffer_size="
                                     f"{buffer.buffer_size}")
                getattr(buffer, k)[:len(arr)] = arr
    buffer.pos, buffer.full = pos, full
    return buffer.size()


# ---------------------------------------------------------------------------- RNG states
def _inner_envs(venv) -> list:
    return [e.unwrapped for e in getattr(venv, "envs", [])]


def rng_states(model, venvs: dict[str, Any]) -> dict[str, Any]:
    """Every RNG a run draws from: python, numpy global, torch, action space, each env."""
    import torch

    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "action_space": model.action_space.np_random.bit_generator.state,
        "envs": {name: [e.np_random.bit_generator.state for e in _inner_envs(v)] for name, v in venvs.items()},
    }


def restore_rng_states(states: dict[str, Any], model, venvs: dict[str, Any]) -> None:
    """Inverse of :func:`rng_states`."""
    import torch

    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])
    model.action_space.np_random.bit_generator.state = states["action_space"]
    for name, v in venvs.items():
        for env, st in zip(_inner_envs(v), states["envs"].get(name, []), strict=False):
            env.np_random.bit_generator.state = st


# ---------------------------------------------------------------------------- checkpoints
def checkpoint_root(run_dir: PathLike) -> Path:
    return Path(run_dir) / "checkpoints"


def write_state_checkpoint(run_dir: PathLike, prefix: str, index: int, state: dict[str, Any], keep: int) -> Path:
    """Write ``checkpoints/<prefix>_<index>/state.npz``, then ``latest.json`` naming it (key
    ``folder``); keep the newest ``keep`` folders of that prefix. The layout of the learners whose
    whole state is one tree (fast SAC, apg)."""
    root = checkpoint_root(run_dir)
    folder = root / f"{prefix}_{int(index)}"
    atomic_write_bytes(folder / STATE_FILE, dumps_state(state))
    atomic_write_json(root / "latest.json", {prefix: int(index), "folder": folder.name})
    n = len(prefix) + 1
    old = sorted((p for p in root.glob(f"{prefix}_*") if p.is_dir() and p.name[n:].isdigit()),
                 key=lambda p: int(p.name[n:]))
    for p in old[:-max(1, keep)]:
        shutil.rmtree(p, ignore_errors=True)
    return folder


def latest_state_checkpoint(run_dir: PathLike) -> Optional[Path]:
    """The folder ``checkpoints/latest.json`` names (:func:`write_state_checkpoint`), or None when
    the run has none.

    Raises
    ------
    CheckpointError
        One line: ``latest.json`` is malformed or names a folder outside ``checkpoints/``.
    """
    root = checkpoint_root(run_dir)
    marker = root / "latest.json"
    if not marker.is_file():
        return None
    doc = read_json(marker, "checkpoints/latest.json")
    return inside(root, doc.get("folder") if isinstance(doc, dict) else None, f"{marker}: folder")


def state_resume_point(run_dir: PathLike) -> Optional[Path]:
    """What resuming a run of :func:`write_state_checkpoint`'s layout reads: its latest folder,
    the state loaded and checked (None when it has none)."""
    folder = latest_state_checkpoint(run_dir)
    if folder is not None:
        _load_tree(folder / STATE_FILE)
    return folder


def save_checkpoint(run_dir: PathLike, model, state: dict[str, Any], keep: int = 2) -> Path:
    """Write a full checkpoint of ``model`` at its current timestep; keep the newest ``keep``."""
    root = checkpoint_root(run_dir)
    folder = root / f"step_{model.num_timesteps:09d}"
    folder.mkdir(parents=True, exist_ok=True)
    atomic_save_model(model, folder / "model.zip")
    save_replay_buffer(model.replay_buffer, folder / "replay_buffer.npz")
    atomic_write_bytes(folder / STATE_FILE, dumps_state(state))
    atomic_write_json(root / "latest.json", {"timesteps": int(model.num_timesteps), "path": folder.name})
    old = sorted(p for p in root.glob("step_*") if p.is_dir() and p != folder)
    for p in old[:max(0, len(old) - max(keep, 1) + 1)]:
        shutil.rmtree(p, ignore_errors=True)
    return folder


def latest_checkpoint(run_dir: PathLike) -> Optional[Path]:
    """The folder of the newest complete checkpoint of a run, or None when there is none.

    Raises
    ------
    CheckpointError
        ``latest.json`` is not JSON, names no folder, or names one outside ``checkpoints/``.
    """
    root = checkpoint_root(run_dir)
    marker = root / "latest.json"
    if not marker.is_file():
        return None
    doc = read_json(marker, "checkpoints/latest.json")
    if not isinstance(doc, dict):
        raise CheckpointError(f"{marker}: expected a JSON object, got {type(doc).__name__}")
    folder = inside(root, doc.get("path"), f"{marker}: path")
    if (folder / STATE_FILE).is_file():
        return folder
    if (folder / "state.pkl").is_file():
        raise CheckpointError(f"{folder}: holds a pickled state.pkl, which is not loaded (it could run code); "
                              "the run can only restart")
    return None


def load_state(folder: PathLike) -> dict[str, Any]:
    """The training state (``state.npz``) of a checkpoint folder; never unpickles."""
    state = _load_tree(Path(folder) / STATE_FILE)
    if not isinstance(state, dict):
        raise CheckpointError(f"{Path(folder) / STATE_FILE}: expected a dict of training state")
    return state


def resume_point(run_dir: PathLike) -> Optional[Path]:
    """What resuming an ``algo=sac`` run reads: its newest complete checkpoint, state loaded.

    Returns
    -------
    Path or None
        The checkpoint folder, or None when the run has none yet.

    Raises
    ------
    CheckpointError
        One line: ``latest.json`` or ``state.npz`` is malformed, or names a path outside the run.
    """
    ckpt = latest_checkpoint(run_dir)
    if ckpt is not None:
        load_state(ckpt)
    return ckpt
