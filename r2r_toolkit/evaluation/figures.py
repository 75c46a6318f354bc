"""Paper-style figures (Figs. 3-6): tension, velocity, tracking error and control per section."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from r2r_toolkit.evaluation.harness import Evaluation

FIGURES = ("tension", "velocity", "tracking_error", "control")


def plot_evaluation(ev: Evaluation, out_dir: Path, episode: int = 0) -> list[Path]:
    """One PNG per quantity, one row per section, one line per controller (episode ``episode``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    first = next(iter(ev.trajectories.values()))
    n = first.T.shape[2]
    K = first.T_ref.shape[1]
    t_state = np.arange(K + 1) * first.dt
    t_step = np.arange(K) * first.dt
    paths = []
    spec = {
        "tension": ("tension [N]", lambda tr: (t_state, tr.T[episode]), lambda tr: tr.T_ref[episode]),
        "velocity": ("velocity [m/s]", lambda tr: (t_state, tr.v[episode]), lambda tr: tr.v_ref[episode]),
        "tracking_error": ("T - T_ref [N]",
                           lambda tr: (t_step + tr.dt, tr.T[episode, 1:] - tr.T_ref[episode]), None),
        "control": ("applied action a~ [-]", lambda tr: (t_step, tr.applied[episode]), None),
    }
    for key, (ylabel, series, ref) in spec.items():
        fig, axes = plt.subplots(n, 1, figsize=(7, 1.8 * n + 0.8), sharex=True, squeeze=False)
        for i in range(n):
            ax = axes[i, 0]
            for name, tr in ev.trajectories.items():
                t, y = series(tr)
                ax.plot(t, y[:, i], lw=1.0, label=name)
            if ref is not None:
                ax.step(t_step, ref(first)[:, i], where="post", color="k", ls="--", lw=0.8, label="reference")
            ax.set_ylabel(f"S{i + 1}")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=7, ncol=4)
        axes[-1, 0].set_xlabel("time [s]")
        fig.suptitle(f"{ev.case}: {ylabel} (episode {episode})")
        fig.tight_layout()
        path = out_dir / f"{key}.png"
        tmp = out_dir / f".{key}.tmp.png"
        fig.savefig(tmp, dpi=120)
        plt.close(fig)
        tmp.replace(path)
        paths.append(path)
    return paths
