"""rsl-rl's ``OnPolicyRunner`` with atomic, weights-only checkpoints, and finding them to resume."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Callable, Optional, Union

from r2r_toolkit.controllers.ppo_policy import PPOConfigError, load_weights_only
from r2r_toolkit.training.checkpoint import atomic_write_bytes
from r2r_toolkit.training.safe_state import inside

PathLike = Union[str, Path]
#: where a run's rsl-rl checkpoints go: ``<run dir>/checkpoints/model_<iteration>.pt``
CHECKPOINTS = "checkpoints"


def runner_class():
    """The :class:`AtomicOnPolicyRunner` class (rsl-rl is imported only when it is asked for)."""
    from rsl_rl.runners import OnPolicyRunner

    class AtomicOnPolicyRunner(OnPolicyRunner):
        """OnPolicyRunner whose checkpoints are written through the project's atomic writer
        (:func:`~r2r_toolkit.training.checkpoint.atomic_write_bytes`: a temporary file, fsync'd,
        then renamed) and carry, as ``infos["r2r"]``, what a resumed run needs beyond rsl-rl's own
        state (``extra_state``); they are read back with ``weights_only=True`` (no code runs).

        rsl-rl's own record of the code state (``git/<repo>.diff`` in the log folder, written in
        place for any git repository found around rsl-rl's install) is switched off: a run
        folder holds only the files the toolkit writes, each atomically."""

        extra_state: Optional[Callable[[], dict]] = None

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            for owner in (self, getattr(self, "logger", None)):  # rsl-rl 5.x: the runner; 6.x: its logger
                if isinstance(getattr(owner, "git_status_repos", None), list):
                    owner.git_status_repos.clear()

        def save(self, path: str, infos: Optional[dict] = None) -> None:
            if self.extra_state is not None:
                infos = {**(infos or {}), "r2r": self.extra_state()}
            buf = io.BytesIO()
            super().save(buf, infos)  # rsl-rl's state dict, torch.save'd into memory (its writer gets no file)
            atomic_write_bytes(path, buf.getvalue())

        def load(self, path: str, load_cfg: Optional[dict] = None, strict: bool = True,
                 map_location: Optional[str] = None) -> dict:
            """rsl-rl's ``load`` reading the checkpoint with ``weights_only=True`` (it runs no code)."""
            loaded = load_weights_only(Path(path), map_location)
            if self.alg.load(loaded, load_cfg, strict):
                self.current_learning_iteration = loaded["iter"]
            return loaded["infos"]

    return AtomicOnPolicyRunner


def latest_rsl_rl_checkpoint(run_dir: PathLike) -> Optional[Path]:
    """The run's newest rsl-rl checkpoint ``checkpoints/model_<iteration>.pt`` (None if none)."""
    found = []
    for p in (Path(run_dir) / CHECKPOINTS).glob("model_*.pt"):
        try:
            found.append((int(p.stem.split("_", 1)[1]), p))
        except ValueError:
            continue
    return max(found)[1] if found else None


def resume_checkpoint(run_dir: PathLike) -> Optional[tuple[Path, dict]]:
    """(newest checkpoint, its contents) of a run, checked for resuming; None when it has none.

    Raises
    ------
    PPOConfigError
        One line: the checkpoint is outside the run, not a plain weights file, or holds no resume state.
    """
    run_dir = Path(run_dir)
    ckpt = latest_rsl_rl_checkpoint(run_dir)
    if ckpt is None:
        return None
    ckpt = inside(run_dir, str(ckpt.relative_to(run_dir)), "PPO checkpoint")
    saved = load_weights_only(ckpt)
    if (saved.get("infos") or {}).get("r2r") is None:
        raise PPOConfigError(f"resume={run_dir}: {ckpt.name} holds no resume state")
    return ckpt, saved


def resume_point(run_dir: PathLike) -> Optional[Path]:
    """What resuming a PPO run reads: its newest rsl-rl checkpoint, with the resume state in it.

    Returns
    -------
    Path or None
        ``checkpoints/model_<iteration>.pt``, or None when the run has none yet.

    Raises
    ------
    PPOConfigError
        One line: the checkpoint is outside the run, not a plain weights file, or holds no resume state.
    """
    found = resume_checkpoint(run_dir)
    return None if found is None else found[0]


def restore(runner: Any, ckpt: Path, resumed_it: int) -> None:
    """Load ``ckpt`` (weights, optimiser, normalisers, iteration) into a fresh runner so that
    ``learn`` continues with iteration ``resumed_it + 1``."""
    # rsl-rl >= 6 starts at the loaded iteration + 1 (a fresh runner holds None); 5.x at the
    # runner's counter itself (a fresh runner holds 0)
    starts_after = runner.current_learning_iteration is None
    runner.load(str(ckpt))
    if not starts_after:
        runner.current_learning_iteration = resumed_it + 1

