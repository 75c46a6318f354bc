"""Report figures: the learning curve (Fig. 2) and controller trajectories (Figs. 3-6)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from r2r_toolkit.reporting.runs import TrainingRun
from r2r_toolkit.reporting.tables import group_by_learner_and_curriculum

COLORS = {"sac": "tab:blue", "zoo": "tab:cyan", "mpc": "tab:purple", "lqr": "tab:orange", "pi": "tab:green", "feedforward": "tab:gray",
          "ppo": "tab:red"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        p = out / f"{stem}.{ext}"
        tmp = p.with_name(f".{p.name}.tmp")
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format=ext)
        tmp.replace(p)
        paths.append(p)
    _plt().close(fig)
    return paths


def learning_curve(runs: Sequence[TrainingRun], out: Path, baselines: Optional[dict[str, float]] = None,
                   stem: str = "learning_curve") -> list[Path]:
    """Mean ± std of the evaluation reward over seeds per curriculum, seeds faint, phase switches
    as vertical lines, baseline episode rewards dashed, the best mean marked with a star.

    The curve is evaluated on the current phase's distribution (as in the paper), so it is not
    directly comparable to the baselines' nominal-case rewards; the dashed lines give scale.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    groups = group_by_learner_and_curriculum(runs)
    palette = ["tab:blue", "tab:green", "tab:red", "tab:brown", "tab:purple", "tab:olive", "tab:cyan"]
    for i, (cur, rs) in enumerate(groups.items()):
        color = palette[i % len(palette)]
        steps = sorted(set().union(*[set(r.curve["timesteps"]) for r in rs]))
        mat = np.full((len(rs), len(steps)), np.nan)
        for j, r in enumerate(rs):
            idx = {s: k for k, s in enumerate(steps)}
            for s, val in zip(r.curve["timesteps"], r.curve["eval_mean_reward"], strict=True):
                mat[j, idx[s]] = val
            ax.plot(r.curve["timesteps"], r.curve["eval_mean_reward"], color=color, alpha=0.25, lw=0.8)
        mean, std = np.nanmean(mat, axis=0), np.nanstd(mat, axis=0)
        label = f"{cur} (n={len(rs)})"
        ax.plot(steps, mean, color=color, lw=2, label=label)
        ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.15)
        if len(steps):
            k = int(np.nanargmax(mean))
            ax.plot(steps[k], mean[k], marker="*", ms=14, color="tab:orange", mec="k",
                    label=f"best mean {mean[k]:.3g} @ {steps[k]:,}")
        total = rs[0].total_timesteps
        for end in rs[0].phase_ends[:-1]:
            ax.axvline(end * total, color=color, ls=":", lw=1)
    for name, val in (baselines or {}).items():
        ax.axhline(val, ls="--", lw=1, color=COLORS.get(name, "k"), label=f"{name.upper()} nominal reward {val:.3f}")
    lo = np.nanmin(np.concatenate([r.curve["eval_mean_reward"].to_numpy() for r in runs])) if runs else -1
    if lo < -50:  # early policies can score -1e4: a symmetric log axis keeps both ends readable
        ax.set_yscale("symlog", linthresh=5.0)
        ax.set_ylim(bottom=lo * 1.5, top=6.0)
    else:
        ax.set_ylim(bottom=lo - 0.5, top=5.3)
    ax.set_xlabel("training timesteps")
    ax.set_ylabel("mean evaluation reward (5 episodes)")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, out, stem)


DIAG_PANELS = (("ent_coef", "temperature alpha", True), ("policy_std", "policy std (pre-tanh)", True),
               ("critic_loss", "critic loss (learner units)", True), ("q_bias", "Q - MC return (reward units)", "symlog"),
               ("ep_reward", "training episode reward", "symlog"), ("hard_limit_fraction", "episodes at a hard limit", False))


def diagnostics_figure(runs: Sequence[TrainingRun], out: Path, stem: str = "sac_diagnostics") -> list[Path]:
    """The SAC instruments (``diagnostics.csv``) of every run that has them, one colour per
    (learner, curriculum) group, seeds as separate thin lines."""
    runs = [r for r in runs if r.diagnostics is not None and len(r.diagnostics)]
    if not runs:
        return []
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    palette = ["tab:blue", "tab:green", "tab:red", "tab:brown", "tab:purple", "tab:olive", "tab:cyan"]
    for i, (label, rs) in enumerate(group_by_learner_and_curriculum(runs).items()):
        color = palette[i % len(palette)]
        for j, r in enumerate(rs):
            d = r.diagnostics
            for ax, (col, _title, _scale) in zip(axes.flat, DIAG_PANELS, strict=True):
                if col in d:
                    ax.plot(d["timesteps"], d[col], color=color, lw=1, alpha=0.8,
                            label=f"{label} (n={len(rs)})" if j == 0 else None)
    for ax, (_col, title, scale) in zip(axes.flat, DIAG_PANELS, strict=True):
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        if scale is True:
            ax.set_yscale("log")
        elif scale == "symlog":
            ax.set_yscale("symlog", linthresh=1.0)
    for ax in axes[-1]:
        ax.set_xlabel("training timesteps")
    axes[0, 0].legend(fontsize=7)
    return _save(fig, out, stem)


def trajectory_figures(series: dict[str, dict[str, np.ndarray]], out: Path, prefix: str, episode: int = 0,
                       step_section: Optional[int] = None) -> list[Path]:
    """Tension, velocity, tracking-error and control figures, one row per section, controllers overlaid.

    Parameters
    ----------
    series : dict
        controller -> arrays of :func:`r2r_toolkit.reporting.runs.load_trajectories`.
    prefix : str
        File-name prefix (e.g. the case name).
    """
    plt = _plt()
    paths: list[Path] = []
    any_tr = next(iter(series.values()))
    n = any_tr["T"].shape[-1]
    dt = any_tr["dt"]
    K = any_tr["T_ref"].shape[1]
    t_state = np.arange(K + 1) * dt
    t_step = np.arange(K) * dt
    panels = [("tension", "T", "T_ref", "tension (N)"), ("velocity", "v", "v_ref", "velocity (m/s)")]
    for stem, key, ref, ylabel in panels:
        fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.5), sharex=True, squeeze=False)
        for i in range(n):
            ax = axes[i, 0]
            for name, tr in series.items():
                ax.plot(t_state, tr[key][episode, :, i], color=COLORS.get(name), lw=1, label=name.upper())
            ax.plot(t_step, next(iter(series.values()))[ref][episode, :, i], "k--", lw=0.8, label="reference")
            ax.set_ylabel(f"sec {i + 1}\n{ylabel}", fontsize=8)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, ncol=len(series) + 1)
        axes[-1, 0].set_xlabel("time (s)")
        paths += _save(fig, out, f"{prefix}_{stem}")
    fig, axes = plt.subplots(2, n, figsize=(3.2 * n, 4.5), sharex=True, squeeze=False)
    for i in range(n):
        for name, tr in series.items():
            axes[0, i].plot(t_step, tr["T"][episode, 1:, i] - tr["T_ref"][episode, :, i], color=COLORS.get(name),
                            lw=0.8, label=name.upper())
            axes[1, i].plot(t_step, tr["v"][episode, 1:, i] - tr["v_ref"][episode, :, i], color=COLORS.get(name), lw=0.8)
        axes[0, i].set_title(f"section {i + 1}", fontsize=9)
        axes[1, i].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("tension error (N)")
    axes[1, 0].set_ylabel("velocity error (m/s)")
    axes[0, 0].legend(fontsize=7)
    paths += _save(fig, out, f"{prefix}_tracking_error")
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.5), sharex=True, squeeze=False)
    for i in range(n):
        for name, tr in series.items():
            axes[i, 0].plot(t_step, tr["torque"][episode, :, i], color=COLORS.get(name), lw=0.8, label=name.upper())
        axes[i, 0].set_ylabel(f"roller {i + 1}\ntorque (N m)", fontsize=8)
        axes[i, 0].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    paths += _save(fig, out, f"{prefix}_control")
    return paths
