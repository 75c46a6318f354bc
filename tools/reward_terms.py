"""Split each controller's episode reward into the terms of Eq. 4, from an evaluation's trajectories.

    python tools/reward_terms.py <eval folder> [<eval folder> ...]

An eval folder is what ``r2r eval`` writes, or a training run's ``final_eval/<case>``: it holds
``trajectories.npz`` and the ``config.yaml`` of its task. For every controller in it the script
prints the mean over episodes of each term's sum over the episode (tension, velocity, effort,
smoothness, violation, success; the reward's own weights and scale) and their total beside the
recorded episode reward, so the split is checked against the reward the episodes earned.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def split(folder: Path) -> list[tuple[str, np.ndarray, float]]:
    """``(controller, mean term sums (6,), mean recorded reward)`` for each controller of ``folder``."""
    from omegaconf import OmegaConf

    from r2r_toolkit.config.build import task_from_cfg
    from r2r_toolkit.task.reward import reward_contributions, reward_terms

    spec = task_from_cfg(OmegaConf.load(folder / "config.yaml").task)
    d = np.load(folder / "trajectories.npz", allow_pickle=False)
    names = sorted({k.split("__")[0] for k in d.files if "__" in k})
    out = []
    for c in names:
        T, v = d[f"{c}__T"][:, 1:], d[f"{c}__v"][:, 1:]
        signal = d[f"{c}__applied"] if spec.reward.effort_signal == "smoothed" else d[f"{c}__action"]
        prev = np.concatenate([np.zeros_like(signal[:, :1]), signal[:, :-1]], axis=1)
        terms = reward_terms(spec.reward, T, v, d[f"{c}__T_ref"], d[f"{c}__v_ref"], signal, prev)
        parts = reward_contributions(spec.reward, terms)  # (episodes, steps, 6)
        steps = np.arange(parts.shape[1])[None, :] < d[f"{c}__length"][:, None]
        sums = (parts * steps[..., None]).sum(axis=1).mean(axis=0)
        out.append((c, sums, float(d[f"{c}__reward"].sum(axis=1).mean())))
    return out


def main() -> None:
    from r2r_toolkit.task.reward import REWARD_TERM_NAMES

    if len(sys.argv) < 2:
        sys.exit(__doc__.splitlines()[2].strip())
    for arg in sys.argv[1:]:
        folder = Path(arg)
        if not (folder / "trajectories.npz").is_file() or not (folder / "config.yaml").is_file():
            sys.exit(f"error: {folder}: no trajectories.npz and config.yaml (an r2r eval folder)")
        print(f"{folder}: mean over episodes of each term's episode sum")
        print(f"{'controller':<14}" + "".join(f"{n:>13}" for n in (*REWARD_TERM_NAMES, "total", "recorded")))
        for c, sums, recorded in split(folder):
            print(f"{c:<14}" + "".join(f"{x:>13.6g}" for x in (*sums, sums.sum(), recorded)))


if __name__ == "__main__":
    main()
