"""Where in the episode controllers gain or lose line MAE: each time window's share of it, side by side.

    python tools/window_scores.py [--controllers lqr,zoo,lqr_reward,mpc] [--runs <run dir> ...]
                                  [--windows 0,0.5,1,1.5,2.5,5] [--cases step,mismatch_ea_high,...]

Every controller runs the case's own episodes (its seeds, its line, its noise), as ``r2r eval``
would. The line MAE is the mean over episodes, steps and sections of ``|T_k+1 - T_ref,k|``, so it is
the sum of its windows' shares: a window from t0 to t1 [s] contributes the sum of its steps'
section-mean absolute errors divided by the episode's length. The table gives each share [N] and
its difference from the first controller's, so a difference of line MAE between two controllers
splits into the windows where it arises. ``--runs`` adds saved actors (a run's ``last_actor.npz``,
or ``--model best``), named by their folder. Episodes ended early are refused: their windows would
not add up to the line MAE.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def window_shares(trajectories, edges_s: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The line MAE's share of each time window, and the sections' MAEs.

    Parameters
    ----------
    trajectories : r2r_toolkit.evaluation.rollout.Trajectories
        Whole episodes (none ended early).
    edges_s : list of float
        Window edges [s], increasing, from 0 to the episode's length.

    Returns
    -------
    shares : ndarray, shape (len(edges_s) - 1,)
        Each window's share of the line MAE [N]; they sum to the line MAE.
    sections : ndarray, shape (N,)
        Every section's MAE [N].
    """
    tr = trajectories
    K = tr.T_ref.shape[1]
    if (tr.length != K).any():
        raise ValueError(f"{tr.controller}: {int((tr.length != K).sum())} episode(s) ended before step {K}; "
                         "their windows would not add up to the line MAE")
    err = np.abs(tr.T[:, 1:K + 1] - tr.T_ref[:, :K])  # (E, K, N) [N], each state against its step's reference
    per_step = err.mean(axis=(0, 2))  # (K,)
    idx = np.rint(np.asarray(edges_s, dtype=float) / tr.dt).astype(int)
    if idx[0] != 0 or idx[-1] != K or (np.diff(idx) <= 0).any():
        raise ValueError(f"--windows {','.join(map(str, edges_s))}: edges must increase from 0 to the episode's "
                         f"{K * tr.dt:g} s")
    shares = np.array([per_step[a:b].sum() / K for a, b in zip(idx[:-1], idx[1:], strict=True)])
    return shares, err.mean(axis=(0, 1))


def main(argv: list[str] | None = None) -> None:
    from r2r_toolkit.config import compose, task_from_cfg
    from r2r_toolkit.controllers.factory import build_controller, load_controller_node
    from r2r_toolkit.controllers.learned import NumpyPolicyController
    from r2r_toolkit.evaluation.harness import case_env
    from r2r_toolkit.evaluation.rollout import rollout

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", default="lqr,zoo,lqr_reward,mpc",
                   help="comma-separated conf/controller names; the first is the reference (default lqr,zoo,lqr_reward,mpc)")
    p.add_argument("--runs", nargs="*", default=[], help="run folders whose actor to add")
    p.add_argument("--model", default="last", choices=("last", "best"), help="which actor of --runs (default last)")
    p.add_argument("--windows", default="0,0.5,1,1.5,2.5,5", help="window edges [s] (default 0,0.5,1,1.5,2.5,5)")
    p.add_argument("--cases", default="step,mismatch_ea_high,mismatch_j_high,mismatch_per_roller",
                   help="comma-separated conf/case names")
    a = p.parse_args(argv)
    try:
        edges = [float(x) for x in a.windows.split(",")]
    except ValueError:
        p.error(f"--windows {a.windows!r}: expected comma-separated seconds, e.g. 0,0.5,1,5")
    for case in a.cases.split(","):
        cfg = compose("eval", [f"case={case}"])
        env, plant, _ = case_env(cfg)
        task = task_from_cfg(cfg.task)
        ctrls = {n: build_controller(load_controller_node(cfg, n), plant, task, n) for n in a.controllers.split(",")}
        for d in a.runs:
            ctrls[Path(d).name] = NumpyPolicyController(plant, task, d, model=a.model)
        heads = [f"{t0:g}-{t1:g} s" for t0, t1 in zip(edges[:-1], edges[1:], strict=True)]
        print(f"\n{case}: the line MAE's share of each window (N), and its difference from {next(iter(ctrls))}'s\n")
        print("| controller | sections (N) | line MAE (N) | " + " | ".join(heads) + " |")
        print("|---|---|---|" + "---|" * len(heads))
        ref = None
        for name, ctrl in ctrls.items():
            tr = rollout(env, ctrl, int(cfg.case.n_episodes), int(cfg.case.seed))
            try:
                shares, sections = window_shares(tr, edges)
            except ValueError as exc:
                sys.exit(f"window_scores: {exc}")
            ref = shares if ref is None else ref
            cells = [f"{s:.5f} ({s - r:+.5f})" for s, r in zip(shares, ref, strict=True)]
            print(f"| {name} | " + " / ".join(f"{x:.4f}" for x in sections) + f" | {shares.sum():.5f} | "
                  + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
