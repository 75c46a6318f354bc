"""Training state as JSON plus arrays: saved and loaded without pickle, so a file runs no code.

A state is a tree of dicts, lists, tuples, str, int, float, bool, None, numpy arrays and
scalars, torch tensors and numpy ``Generator`` objects. :func:`save_state` writes it as one
``.npz``: every array under ``a<i>`` and the tree itself, as JSON with each array replaced by
its index, under ``__tree__``. :func:`load_state` reads it with ``np.load(allow_pickle=False)``
and ``json.loads``: a file that holds anything else (a pickled object array, a crafted zip) is
refused with :class:`CheckpointError`, never executed.

Every path that a run dir's own files name (``checkpoints/latest.json``) goes through
:func:`inside`, which refuses one that resolves outside the run dir.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any, Union

import numpy as np

from r2r_toolkit.errors import CheckpointError

PathLike = Union[str, os.PathLike]
TREE_KEY = "__tree__"
FORMAT = "r2r-state-1"


# ---------------------------------------------------------------------------- paths
def inside(root: PathLike, relative: Any, what: str = "path") -> Path:
    """``root / relative`` resolved, refused unless it stays inside ``root``.

    Raises
    ------
    CheckpointError
        ``relative`` is not a non-empty string, or it (or a link on the way) leads outside ``root``.
    """
    if not isinstance(relative, str) or not relative:
        raise CheckpointError(f"{what}={relative!r}: must be a non-empty relative path inside {root}")
    base = Path(root).resolve()
    target = (base / relative).resolve()
    if target != base and base not in target.parents:
        raise CheckpointError(f"{what}={relative!r}: resolves outside {root}")
    return target


def read_json(path: PathLike, what: str = "file") -> Any:
    """A JSON file's content; :class:`CheckpointError` (one line) when unreadable or not JSON."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise CheckpointError(f"{what}={path}: cannot read ({err.strerror or err})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{what}={path}: not valid JSON ({str(err).splitlines()[0]})") from None


# ---------------------------------------------------------------------------- codec
def _encode(obj: Any, arrays: list) -> Any:
    import torch

    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else {"f": repr(obj)}
    if isinstance(obj, dict):
        return {"d": [[_encode(k, arrays), _encode(v, arrays)] for k, v in obj.items()]}
    if isinstance(obj, list):
        return {"l": [_encode(v, arrays) for v in obj]}
    if isinstance(obj, tuple):
        return {"t": [_encode(v, arrays) for v in obj]}
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu()
        dtype = str(t.dtype).removeprefix("torch.")
        if t.dtype == torch.bfloat16:
            t = t.view(torch.int16)
        arrays.append(t.numpy().copy())
        return {"T": len(arrays) - 1, "dtype": dtype}
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError("object arrays cannot be saved without pickle")
        arrays.append(obj)
        return {"a": len(arrays) - 1}
    if isinstance(obj, np.generic):
        arrays.append(np.asarray(obj))
        return {"s": len(arrays) - 1}
    if isinstance(obj, np.random.Generator):
        return {"rng": _encode(obj.bit_generator.state, arrays)}
    raise TypeError(f"cannot save a {type(obj).__name__} in a training state (JSON and arrays only)")


def _decode(node: Any, arrays: dict) -> Any:
    import torch

    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise CheckpointError(f"state tree: unexpected node {str(node)[:60]!r}")
    (tag, val), *rest = node.items()
    if tag == "d":
        return {_decode(k, arrays): _decode(v, arrays) for k, v in val}
    if tag == "l":
        return [_decode(v, arrays) for v in val]
    if tag == "t":
        return tuple(_decode(v, arrays) for v in val)
    if tag == "f":
        return float(val)
    if tag in ("a", "s", "T"):
        arr = arrays[f"a{int(val)}"]
        if tag == "a":
            return arr
        if tag == "s":
            return arr[()]
        dtype = str(node.get("dtype"))
        if dtype == "bfloat16":
            return torch.from_numpy(arr.copy()).view(torch.bfloat16)
        t = torch.from_numpy(arr.copy())
        if str(t.dtype).removeprefix("torch.") != dtype:
            raise CheckpointError(f"state tree: tensor dtype {dtype!r} does not match its array ({arr.dtype})")
        return t
    if tag == "rng":
        state = _decode(val, arrays)
        name = state.get("bit_generator") if isinstance(state, dict) else None
        if name not in ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937"):
            raise CheckpointError(f"state tree: unknown bit generator {name!r}")
        g = np.random.Generator(getattr(np.random, name)())
        g.bit_generator.state = state
        return g
    raise CheckpointError(f"state tree: unknown tag {tag!r}")


def dumps_state(tree: Any) -> bytes:
    """The ``.npz`` bytes of a state tree (see the module docstring)."""
    arrays: list = []
    doc = {"format": FORMAT, "tree": _encode(tree, arrays)}
    bio = io.BytesIO()
    np.savez(bio, **{TREE_KEY: np.asarray(json.dumps(doc))}, **{f"a{i}": a for i, a in enumerate(arrays)})
    return bio.getvalue()


def load_state(path: PathLike) -> Any:
    """Read a state tree written by :func:`dumps_state`; never unpickles.

    Raises
    ------
    CheckpointError
        The file is missing, not an ``.npz`` of this format, or holds pickled data.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise CheckpointError(f"state file {path}: does not exist") from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, KeyError) as err:
        raise CheckpointError(f"state file {path}: unreadable ({str(err).splitlines()[0] if str(err) else type(err).__name__})") from None
    if TREE_KEY not in arrays:
        raise CheckpointError(f"state file {path}: no {TREE_KEY} entry (not a training state)")
    try:
        doc = json.loads(str(arrays.pop(TREE_KEY)))
    except json.JSONDecodeError as err:
        raise CheckpointError(f"state file {path}: {TREE_KEY} is not JSON ({err})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CheckpointError(f"state file {path}: format {doc.get('format') if isinstance(doc, dict) else doc!r}, "
                              f"expected {FORMAT}")
    try:
        return _decode(doc["tree"], arrays)
    except CheckpointError as err:
        raise CheckpointError(f"state file {path}: {err}") from None
    except (KeyError, ValueError, TypeError) as err:
        raise CheckpointError(f"state file {path}: malformed tree ({err})") from None
