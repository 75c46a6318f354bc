"""The policy zoo: trained actors shipped with the package, each with a card.

An entry is ``policies/<name>.npz`` (a numpy actor, :class:`r2r_toolkit.training.export.NumpyActor`)
and ``policies/<name>.json`` (its card: the command that trained it, commit, seed, steps, wall
time, learner config, CPU, and its scores on both test cases measured beside the feed-forward
and LQR baselines). ``checkpoint=zoo:<name>`` loads it wherever a checkpoint is taken::

    r2r eval case=nominal controller=sac checkpoint=zoo:three_phase_s43
    r2r zoo                                     # list the entries

:func:`add_entry` (``python tools/zoo_add.py``) builds an entry from a training run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

from r2r_toolkit.errors import ConfigError

ZOO_DIR = Path(__file__).parent / "policies"
PREFIX = "zoo:"


class ZooError(ConfigError):
    """An unknown or broken zoo entry (one-line message)."""


def names() -> list[str]:
    """Entries with both an actor and a card, sorted."""
    return sorted(p.stem for p in ZOO_DIR.glob("*.npz") if p.with_suffix(".json").is_file())


def is_zoo_ref(ref: object) -> bool:
    return isinstance(ref, str) and ref.startswith(PREFIX)


def resolve(ref: str) -> Path:
    """The actor file of ``zoo:<name>``.

    Raises
    ------
    ZooError
        ``checkpoint=zoo:<name>: unknown zoo policy; available: ...``.
    """
    name = ref[len(PREFIX):] if ref.startswith(PREFIX) else ref
    path = ZOO_DIR / f"{name}.npz"
    if name not in names():
        raise ZooError(f"checkpoint={PREFIX}{name}: unknown zoo policy; available: {', '.join(names()) or 'none'}")
    return path


def card(name: str) -> dict:
    """The card of entry ``name``."""
    resolve(name)
    return json.loads((ZOO_DIR / f"{name}.json").read_text())


def entries() -> list[dict]:
    """Every card, sorted by name."""
    return [card(n) for n in names()]


def summary_rows() -> list[dict]:
    """One flat row per entry for ``r2r zoo`` (pandas-friendly)."""
    rows = []
    for c in entries():
        s = c.get("scores", {})

        def mean(case: str, key: str, s: dict = s) -> Optional[float]:
            return (s.get(case, {}).get(key) or {}).get("mean")

        rows.append({"name": c["name"], "learner": c.get("learner"), "curriculum": c.get("curriculum"),
                     "seed": c.get("seed"), "steps": c.get("steps"), "model": c.get("model"),
                     "nominal_tension_mae": mean("nominal", "tension_mae"), "step_mae": mean("step", "step_mae"),
                     "wall_time_min": round(float(c.get("wall_time_s") or 0.0) / 60.0, 1),
                     "description": c.get("description", "")})
    return rows
