"""The CSV log writer rsl-rl's runner writes ``learning_curve.csv`` through."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Optional

from rsl_rl.utils.log_writer import LogWriter

from r2r_toolkit.training.checkpoint import atomic_write_bytes

#: rsl-rl renamed some tags between releases (5.x "Loss/learning_rate", "Train/mean_reward";
#: 6.x "Optimizer/learning_rate", "Training/mean_reward"): the CSV keeps one name for each.
_STABLE_COLUMNS = {
    "Loss/learning_rate": "learning_rate", "Optimizer/learning_rate": "learning_rate",
    "Train/mean_reward": "train_mean_reward", "Training/mean_reward": "train_mean_reward",
    "Train/mean_episode_length": "train_mean_episode_length",
    "Training/mean_episode_length": "train_mean_episode_length",
}

#: how rsl-rl's ``cfg["logger"]["class_name"]`` names :class:`CsvLogWriter`
CSV_LOGGER = "r2r_toolkit.training.ppo.logger:CsvLogWriter"


def column_name(tag: str) -> str:
    """CSV column for an rsl-rl scalar tag: a version-stable name, else the tag with ``/`` -> ``_``."""
    tag = tag.strip("/")
    return _STABLE_COLUMNS.get(tag, tag.replace("/", "_"))


class CsvLogWriter(LogWriter):
    """rsl-rl log writer that keeps every scalar of every iteration in one CSV (pandas reads it).

    rsl-rl builds it from ``cfg["logger"] = {"class_name": CSV_LOGGER, "csv_path": ...,
    "steps_per_iteration": ...}``; the file is rewritten atomically after each iteration, and
    rsl-rl's config beside it (``rsl_rl_cfg.json``) too.
    """

    def __init__(self, log_dir: str, csv_path: str, steps_per_iteration: int = 0,
                 keep_until: Optional[int] = None) -> None:
        self.path = Path(csv_path)
        self.steps_per_iteration = int(steps_per_iteration)
        self.rows: dict[int, dict[str, float]] = {}
        self._last = None
        if keep_until is not None and self.path.is_file():  # a resumed run: rows up to its checkpoint
            with self.path.open(newline="") as f:
                for row in csv.DictReader(f):
                    it = int(row.pop("iteration"))
                    row.pop("env_steps", None)
                    if it <= keep_until:
                        self.rows[it] = {k: float(v) for k, v in row.items() if v != ""}

    def add_scalar(self, tag: str, scalar_value: Any, global_step: int) -> None:
        if tag.endswith("/time"):  # rsl-rl's wall-time-indexed duplicates
            return
        if self._last is not None and global_step != self._last:
            self.flush()
        self._last = global_step
        row = self.rows.setdefault(int(global_step), {})
        row[column_name(tag)] = float(scalar_value)

    def flush(self) -> None:
        cols = sorted({c for r in self.rows.values() for c in r})
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["iteration", "env_steps", *cols])
        for it in sorted(self.rows):
            r = self.rows[it]
            w.writerow([it, (it + 1) * self.steps_per_iteration, *[r.get(c, "") for c in cols]])
        atomic_write_bytes(self.path, buf.getvalue().encode())

    # the rest of rsl-rl's LogWriter interface
    def store_config(self, env_cfg: Any, train_cfg: dict) -> None:
        atomic_write_bytes(self.path.with_name("rsl_rl_cfg.json"),
                           json.dumps({"env": env_cfg, "train": train_cfg}, indent=2, default=str).encode())

    def save_model(self, model_path: Any, it: int) -> None:
        pass

    def save_file(self, path: str) -> None:
        pass

    def save_video(self, video: Any, it: int) -> None:
        pass

    def stop(self) -> None:
        self.flush()
