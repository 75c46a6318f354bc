"""Build a zoo entry from a training run: copy its actor, score it, write its card."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Optional, Sequence

from r2r_toolkit.cpu import cpu_description
from r2r_toolkit.zoo import ZOO_DIR


def git_commit(root: Optional[Path] = None) -> Optional[str]:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=root or Path(__file__).parent, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def score_actor(actor: Path, cases: Sequence[str] = ("nominal", "step"), baselines: Sequence[str] = ("feedforward", "lqr"),
                n_episodes: Optional[int] = None) -> dict[str, dict]:
    """Scores of a numpy actor and of ``baselines`` on each case, through the evaluation harness
    on the paper's plant and task (``{case: {controller: {metric: {mean, std, n}}}}``)."""
    from omegaconf import OmegaConf

    from r2r_toolkit.config import compose
    from r2r_toolkit.evaluation import evaluate

    out = {}
    for case in cases:
        names = ",".join(["numpy_policy", *baselines])
        cfg = compose("eval", [f"case={case}", f"checkpoint={actor}", f"controllers=[{names}]"])
        if n_episodes is not None:
            OmegaConf.set_struct(cfg, False)
            cfg.case.n_episodes = int(n_episodes)
        ev = evaluate(cfg)
        out[case] = {("policy" if k == "numpy_policy" else k): v for k, v in ev.summary.items()}
    return out


def add_entry(run_dir: Path, name: str, which: str, command: str, description: str,
              zoo_dir: Path = ZOO_DIR, commit: Optional[str] = None) -> dict:
    """Copy ``<run_dir>/<which>_actor.npz`` to ``<zoo_dir>/<name>.npz``, score it and write the card.

    ``run_dir`` is one run of a fast SAC job (``curve.csv``, ``summary.json``, ``config.yaml`` of its
    lockstep folder or its own).
    """
    import json

    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_json

    run_dir = Path(run_dir)
    actor = run_dir / f"{which}_actor.npz"
    if not actor.is_file():
        raise FileNotFoundError(f"{actor}: no such actor")
    cfg_file = next((p for p in (run_dir / "config.yaml", run_dir.parent / "config.yaml") if p.is_file()), None)
    cfg = OmegaConf.load(cfg_file) if cfg_file else None
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").is_file() else {}
    steps = summary.get("timesteps")
    if which == "best":
        steps_used = summary.get("best_timesteps")
    else:
        steps_used = steps
    zoo_dir.mkdir(parents=True, exist_ok=True)
    dest = zoo_dir / f"{name}.npz"
    shutil.copyfile(actor, dest)
    scores = score_actor(dest)
    card = {
        "name": name, "description": description, "command": command, "commit": commit or git_commit(),
        "learner": None if cfg is None else str(cfg.algo.get("label") or cfg.algo.get("name")),
        "curriculum": summary.get("curriculum") or (None if cfg is None else str(cfg.curriculum.name)),
        "seed": summary.get("seed"), "steps": steps, "model": which, "model_steps": steps_used,
        "wall_time_s": summary.get("wall_time_s"), "runs_in_batch": summary.get("n_runs_in_batch"),
        "learner_config": None if cfg is None else OmegaConf.to_container(cfg.algo, resolve=True),
        "cpu": cpu_description(),
        "scores": {case: res["policy"] for case, res in scores.items()},
        "baselines_same_run": {case: {k: v for k, v in res.items() if k != "policy"} for case, res in scores.items()},
    }
    key = {"nominal": "tension_mae", "step": "step_mae"}
    card["beats_feedforward"] = {
        case: bool(res["policy"][key[case]]["mean"] < res["feedforward"][key[case]]["mean"])
        for case, res in scores.items() if "feedforward" in res and case in key}
    from r2r_toolkit.evaluation.results import _clean

    card = _clean(card)  # NaN and inf as null: strict JSON
    atomic_write_json(zoo_dir / f"{name}.json", card)
    dest.chmod(0o644)
    (zoo_dir / f"{name}.json").chmod(0o644)
    return card

