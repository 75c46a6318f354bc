"""What references a fast / residual SAC run trained on: its episodes' reference steps, replayed.

A run's training references depend only on its seed, its curriculum and its schedule: each
episode's reference is drawn at its reset from the run's environment generator, with the phase in
force at that step. :func:`training_steps` replays those draws without training (no network, no
plant step), so it can be asked of any finished run. It assumes every episode ran its full
length (no termination), which the run's own ``diagnostics.csv`` can confirm (``episodes`` per
evaluation interval); :func:`full_length_episodes` checks that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def training_steps(trainer) -> np.ndarray:
    """Each training episode's largest reference step, for run 0 of ``trainer``.

    Parameters
    ----------
    trainer : FastSACTrainer
        Freshly built (``t == 0``) from the run's config; it is consumed (its generators advance).

    Returns
    -------
    array (episodes, 3)
        Per episode of full length: start step, phase index, and the largest ``|T_ref(end) -
        T_ref(start)|`` over the sections [N] (0 where the reference does not step).
    """
    if trainer.t != 0:
        raise ValueError(f"training_steps: the trainer is at step {trainer.t}, not a fresh one")
    K, total = trainer.spec.max_steps, trainer.sched.total_timesteps
    rows = []
    for k in range(-(-total // K)):
        if k:  # an episode ends at step k K - 1 and the next is drawn there, in that step's phase
            trainer.t = k * K - 1
            trainer._set_phases()
            trainer._reset_line(0)
        T = trainer.lines[0].T_ref[0]
        rows.append((k * K, trainer.phase[0], float(np.abs(T[-1] - T[0]).max())))
    return np.asarray(rows, np.float64)


def full_length_episodes(member_dir: Path, max_steps: int) -> bool | None:
    """Whether every training episode of a run member ran ``max_steps`` steps, from its
    ``diagnostics.csv`` (None where the file or its ``episodes`` column is absent)."""
    import pandas as pd

    f = Path(member_dir) / "diagnostics.csv"
    if not f.is_file():
        return None
    d = pd.read_csv(f)
    if "episodes" not in d or len(d) < 2:
        return None
    steps = np.diff(np.concatenate([[0], d["timesteps"].to_numpy()]))
    return bool(np.all(d["episodes"].to_numpy() * max_steps == steps))
