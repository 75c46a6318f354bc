"""SB3 callbacks of a training run: evaluation + learning curve + best model, checkpoints, progress.

They share one :class:`RunRecord` (learning-curve rows, best reward, wall time), so a checkpoint
captures everything the other callbacks know and a resumed run continues each of them.
"""

from __future__ import annotations

import csv
import io
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from r2r_toolkit.training.checkpoint import (
    atomic_save_model,
    atomic_write_json,
    atomic_write_text,
    restore_rng_states,
    rng_states,
    save_checkpoint,
)

CURVE_COLUMNS = ("timesteps", "phase", "eval_mean_reward", "eval_std_reward", "wall_time_s", "steps_per_s",
                 "lqr_eval_reward", "feedforward_eval_reward")


@dataclass
class RunRecord:
    """What a run has learnt about itself so far (saved in every checkpoint).

    Attributes
    ----------
    curve : list of dict
        Learning-curve rows, columns :data:`CURVE_COLUMNS` (wall time in s, rate in env steps/s).
    best_mean_reward : float
        Best mean evaluation return (per 500-step episode) so far.
    best_timesteps : int
        Timestep of the best model.
    wall_offset_s : float
        Wall time [s] of earlier attempts of this run (before a resume).
    """

    curve: list = field(default_factory=list)
    diagnostics: list = field(default_factory=list)
    best_mean_reward: float = -np.inf
    best_timesteps: int = -1
    wall_offset_s: float = 0.0
    started: float = field(default_factory=time.perf_counter)

    def wall_time(self) -> float:
        return self.wall_offset_s + time.perf_counter() - self.started

    def to_state(self) -> dict[str, Any]:
        return {"curve": list(self.curve), "diagnostics": list(self.diagnostics),
                "best_mean_reward": self.best_mean_reward,
                "best_timesteps": self.best_timesteps, "wall_time_s": self.wall_time()}

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> RunRecord:
        return cls(curve=list(d["curve"]), diagnostics=list(d.get("diagnostics", [])),
                   best_mean_reward=float(d["best_mean_reward"]),
                   best_timesteps=int(d["best_timesteps"]), wall_offset_s=float(d["wall_time_s"]))


def write_curve(path: Path, rows: list) -> None:
    """Atomically write the learning curve as CSV (pandas reads it)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CURVE_COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in CURVE_COLUMNS})  # baselines' columns: empty where not scored
    atomic_write_text(path, buf.getvalue())


def make_callbacks(run_dir: Path, record: RunRecord, curriculum_cb, eval_env, total_timesteps: int,
                   eval_freq: int, n_eval_episodes: int, eval_seed: int, checkpoint_freq: int,
                   keep: int, progress_bar: bool, resume_state: Optional[dict] = None, task_spec=None) -> list:
    """The run's callbacks, in order: curriculum, evaluation, diagnostics (given ``task_spec``, the
    run's :class:`~r2r_toolkit.task.TaskSpec`), checkpoint, (progress bar)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy

    run_dir = Path(run_dir)

    class EvalCallback(BaseCallback):
        """Evaluate deterministically every ``eval_freq`` steps on the current phase's distribution."""

        def __init__(self) -> None:
            super().__init__()
            self.last_eval = record.curve[-1]["timesteps"] if record.curve else 0
            self.last_wall, self.last_steps = record.wall_time(), self.last_eval
            self._baselines: dict = {}

        def baselines(self) -> dict:
            """LQR and feed-forward on this phase's selection episodes (scored once per phase)."""
            from r2r_toolkit.training.baselines import sb3_selection_returns

            phase = curriculum_cb.phase
            if phase not in self._baselines:
                self._baselines[phase] = sb3_selection_returns(eval_env, eval_seed, n_eval_episodes)
            return self._baselines[phase]

        def evaluate(self) -> None:
            eval_env.seed(eval_seed)  # the same episodes at every evaluation of a phase
            rewards, _ = evaluate_policy(self.model, eval_env, n_eval_episodes=n_eval_episodes,
                                         deterministic=True, return_episode_rewards=True)
            mean, std = float(np.mean(rewards)), float(np.std(rewards))
            wall = record.wall_time()
            rate = (self.num_timesteps - self.last_steps) / max(wall - self.last_wall, 1e-9)
            base = self.baselines()
            row = {"timesteps": int(self.num_timesteps), "phase": curriculum_cb.phase + 1,
                   "eval_mean_reward": mean, "eval_std_reward": std, "wall_time_s": round(wall, 3),
                   "steps_per_s": round(rate, 3), "lqr_eval_reward": base["lqr"],
                   "feedforward_eval_reward": base["feedforward"]}
            record.curve.append(row)
            write_curve(run_dir / "learning_curve.csv", record.curve)
            self.logger.record("eval/mean_reward", mean)
            self.logger.record("eval/std_reward", std)
            self.logger.record("curriculum/phase", curriculum_cb.phase + 1)
            self.logger.record("time/steps_per_s", rate)
            if mean > record.best_mean_reward:
                record.best_mean_reward, record.best_timesteps = mean, int(self.num_timesteps)
                atomic_save_model(self.model, run_dir / "best_model.zip")
                atomic_write_json(run_dir / "best_model.json", {
                    "timesteps": record.best_timesteps, "eval_mean_reward": mean, "eval_std_reward": std,
                    "phase": curriculum_cb.phase + 1})
            self.logger.dump(self.num_timesteps)
            print(f"[eval] step {self.num_timesteps}: phase {curriculum_cb.phase + 1}, reward "
                  f"{mean:.3f} +- {std:.3f} (best {record.best_mean_reward:.3f} at {record.best_timesteps}), "
                  f"{rate:.1f} steps/s", flush=True)
            self.last_eval, self.last_wall, self.last_steps = self.num_timesteps, wall, self.num_timesteps

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last_eval >= eval_freq:
                self.evaluate()
            return True

        def _on_training_end(self) -> None:
            if self.num_timesteps > self.last_eval:
                self.evaluate()

    class CheckpointCallback(BaseCallback):
        """Full checkpoint every ``checkpoint_freq`` steps and at the end of training."""

        def __init__(self) -> None:
            super().__init__()
            self.last = 0

        def venvs(self) -> dict:
            return {"train": self.training_env, "eval": eval_env}

        def _on_training_start(self) -> None:
            self.last = self.num_timesteps
            if resume_state is not None:
                # learn() has reset (and re-seeded) the envs; restore every RNG, then start a
                # fresh episode from the restored generators (the interrupted episode is dropped).
                restore_rng_states(resume_state["rng"], self.model, self.venvs())
                self.model._last_obs = self.training_env.reset()
                self.model._last_episode_starts = np.ones((self.training_env.num_envs,), dtype=bool)

        def save(self) -> None:
            state = {"timesteps": int(self.num_timesteps), "total_timesteps": int(total_timesteps),
                     "phase": curriculum_cb.phase, "switches": list(curriculum_cb.switches),
                     "record": record.to_state(), "rng": rng_states(self.model, self.venvs())}
            save_checkpoint(run_dir, self.model, state, keep=keep)
            self.last = self.num_timesteps

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last >= checkpoint_freq:
                self.save()
            return True

        def _on_training_end(self) -> None:
            if self.num_timesteps > self.last:
                self.save()

    class ProgressCallback(BaseCallback):
        """tqdm bar over the run's total, with the phase and the last evaluation."""

        def _on_training_start(self) -> None:
            from tqdm.auto import tqdm

            tty = sys.stderr.isatty()
            self.bar = tqdm(total=total_timesteps, initial=self.num_timesteps, unit="step",
                            mininterval=1.0 if tty else 30.0, dynamic_ncols=True, desc="train")
            self.seen = self.num_timesteps

        def _on_step(self) -> bool:
            self.bar.update(self.num_timesteps - self.seen)
            self.seen = self.num_timesteps
            last = record.curve[-1]["eval_mean_reward"] if record.curve else float("nan")
            self.bar.set_postfix_str(f"phase {curriculum_cb.phase + 1}, eval {last:.2f}", refresh=False)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    from r2r_toolkit.training.diagnostics import make_sb3_diagnostics_callback

    cbs = [curriculum_cb, EvalCallback()]
    if task_spec is not None:
        cbs.append(make_sb3_diagnostics_callback(run_dir, task_spec.reward, eval_env, eval_freq, n_eval_episodes,
                                                 eval_seed, task_spec.max_steps, record.diagnostics))
    cbs.append(CheckpointCallback())
    if progress_bar:
        cbs.append(ProgressCallback())
    return cbs


def read_json(path: Path) -> Optional[dict]:
    return json.loads(path.read_text()) if path.is_file() else None
