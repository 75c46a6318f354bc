"""``algo=mappo | ippo | isac | masac``: validate, train (or resume) and locate the models of a run.

Run folder::

    <run dir>/config.yaml          the composed config (a resume reads it)
    <run dir>/curve.csv            timesteps, eval_mean_reward and the baselines on the same episodes
    <run dir>/best_policy.npz      the deployable per-roller policy chosen on the selection episodes
    <run dir>/last_policy.npz      the policy at the end of the run
    <run dir>/summary.json         budget, wall time, throughput, the selected model
    <run dir>/checkpoints/step_<line steps>.npz   everything a resume needs (JSON and arrays, never
                                   pickle); the newest two are kept

Every evaluation runs the deterministic policy on the same ``selection_episodes`` episodes (the
curriculum's last phase, drawn from ``seed + eval.seed``: never the test cases' seeds), on which
the decentralised PI, the tuned LQR and the feed-forward are scored once, at the start.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from r2r_toolkit.controllers.marl import POLICY_FILES, model_file  # noqa: F401  (the Learner names run:model_file)
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.training.checkpoint import atomic_write_bytes, atomic_write_json

CONFIG_FILE, CURVE_FILE, SUMMARY_FILE = "config.yaml", "curve.csv", "summary.json"
CHECKPOINTS = "checkpoints"
KEEP_CHECKPOINTS = 2  # newest kept; a resume reads the newest that loads
UPDATES, CRITICS, SHARING = ("ppo", "sac"), ("central", "local"), ("shared", "per_agent")
ACTIVATIONS, REWARD_TRANSFORMS, ENGINES = ("tanh", "elu", "relu"), ("linear", "symlog"), ("fast", "autograd")
#: the baselines scored on the selection episodes (curve columns ``<name>_eval_reward``)
BASELINES = ("pi", "lqr", "feedforward")


class MARLConfigError(ConfigError):
    """A multi-agent learner's option is not allowed (one line naming field and value)."""


# ---------------------------------------------------------------------------- validation
def _choice(o: dict, key: str, allowed: tuple) -> None:
    if str(o[key]) not in allowed:
        raise MARLConfigError(f"algo.{key}={o[key]!r}: allowed {', '.join(allowed)}")


def _number(o: dict, key: str, low: float, high: float = float("inf"), low_open: bool = False,
            integer: bool = False) -> None:
    v = o[key]
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(float(v))
    ok = ok and (float(v) > low if low_open else float(v) >= low) and float(v) <= high
    if integer:
        ok = ok and float(v) == int(v)
    if not ok:
        span = f"{'(' if low_open else '['}{low}, {high}]"
        raise MARLConfigError(f"algo.{key}={v!r}: must be {'an integer' if integer else 'a number'} in {span}")


def check_options(o: dict) -> None:
    """Refuse a bad ``algo`` option of a multi-agent learner (one-line :class:`MARLConfigError`)."""
    from r2r_toolkit.training.marl.lines import BACKENDS

    _choice(o, "update", UPDATES)
    _choice(o, "critic", CRITICS)
    _choice(o, "sharing", SHARING)
    _choice(o, "env_backend", BACKENDS)
    _choice(o, "activation", ACTIVATIONS)
    _choice(o, "engine", ENGINES)
    from r2r_toolkit.training.marl.base import BASES

    _choice(o, "base", BASES)
    _choice(o, "reward_transform", REWARD_TRANSFORMS)
    if not isinstance(o["anchor"], bool):
        raise MARLConfigError(f"algo.anchor={o['anchor']!r}: must be true or false")
    _number(o, "local_ratio", 0.0, 1.0)
    for key in ("num_lines", "total_timesteps", "num_steps", "epochs", "minibatches", "batch_size", "buffer_size",
                "eval_every", "selection_episodes", "checkpoint_every", "torch_threads"):
        _number(o, key, 1, integer=True)
    _number(o, "learning_starts", 0, integer=True)
    for key in ("learning_rate", "reward_scale", "init_std", "actor_out_gain", "clip", "max_grad_norm",
                "init_ent_coef", "updates_per_step", "warmup_std"):
        _number(o, key, 0.0, low_open=True)
    for key in ("gamma", "gae_lambda", "tau"):
        _number(o, key, 0.0, 1.0)
    for key in ("value_coef", "entropy_coef"):
        _number(o, key, 0.0)
    arch = o["net_arch"]
    if not isinstance(arch, (list, tuple)) or not arch or any(
            isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in arch):
        raise MARLConfigError(f"algo.net_arch={arch!r}: must be a non-empty list of positive integers")
    if o.get("target_entropy") is not None:
        _number(o, "target_entropy", -float("inf"))
    if int(o["minibatches"]) > int(o["num_steps"]) * int(o["num_lines"]):
        raise MARLConfigError(f"algo.minibatches={o['minibatches']}: more than the "
                              f"{int(o['num_steps']) * int(o['num_lines'])} line steps of a rollout")


def plant_mix(cfg: dict) -> list:
    """The lines a run trains on: ``algo.plants`` (conf/plant names) composed, else the run's plant."""
    from r2r_toolkit.config import compose, group_options, plant_from_cfg

    names = cfg["algo"].get("plants")
    if not names:
        return [plant_from_cfg(cfg["plant"])]
    if not isinstance(names, (list, tuple)):
        raise MARLConfigError(f"algo.plants={names!r}: must be a list of conf/plant names")
    known = group_options("plant")
    out = []
    for name in names:
        if str(name) not in known:
            raise MARLConfigError(f"algo.plants: {name!r} is not a conf/plant entry; valid: {', '.join(known)}")
        out.append(plant_from_cfg(compose("train", [f"plant={name}"]).plant))
    return out


def validate(cfg: Any) -> None:
    """Check a composed config of a multi-agent learner before any work (one-line ConfigError)."""
    from r2r_toolkit.config import task_from_cfg, to_plain
    from r2r_toolkit.config import validate as validate_cfg
    from r2r_toolkit.training.curriculum import curriculum_phases, require_design_line

    validate_cfg(cfg)
    name = f"algo={cfg.algo.get('name', 'marl')}"
    require_design_line(cfg, name)
    plain = to_plain(cfg)
    o = plain["algo"]
    check_options(o)
    plants = plant_mix(plain)
    if len(plants) > 1 or o.get("plants"):
        if o["critic"] != "local" or o["sharing"] != "shared":
            raise MARLConfigError(f"algo.plants={o['plants']}: a mix of lines needs algo.critic=local and "
                                  f"algo.sharing=shared (got {o['critic']}, {o['sharing']})")
    if not curriculum_phases(plain, task_from_cfg(cfg["task"])):
        raise MARLConfigError("curriculum: a multi-agent run needs a curriculum (e.g. curriculum=three_phase)")


# ---------------------------------------------------------------------------- run folder
def _checkpoints(run_dir: Path) -> list[Path]:
    """The run's checkpoint files, newest first."""
    return sorted((Path(run_dir) / CHECKPOINTS).glob("step_*.npz"), reverse=True)


def resume_point(run_dir: Any) -> Optional[Path]:
    """The newest checkpoint of the run (loaded to check it), or None when the run has none.

    Raises
    ------
    CheckpointError
        One line: the newest checkpoint is unreadable or not a multi-agent training state.
    """
    from r2r_toolkit.training.safe_state import CheckpointError, load_state

    found = _checkpoints(Path(run_dir))
    if not found:
        return None
    tree = load_state(found[0])
    if not isinstance(tree, dict) or "learner" not in tree:
        raise CheckpointError(f"checkpoint {found[0]}: not a multi-agent training state")
    return found[0]


# ---------------------------------------------------------------------------- training
def _reward_fn(o: dict):
    scale, kind = float(o["reward_scale"]), str(o["reward_transform"])

    def fn(r: torch.Tensor) -> torch.Tensor:
        x = scale * r
        return x.sign() * x.abs().log1p() if kind == "symlog" else x
    return fn


def update_class(o: dict):
    """The update of the options: PPO; SAC on the batched engine (local critic, ``engine=fast``); SAC through autograd."""
    if o["update"] == "ppo":
        from r2r_toolkit.training.marl.ppo import PPOUpdate

        return PPOUpdate
    if o["critic"] == "local" and o["engine"] == "fast":
        from r2r_toolkit.training.marl.fast_isac import FastISACUpdate

        return FastISACUpdate
    from r2r_toolkit.training.marl.sac import SACUpdate

    return SACUpdate


def selection_return(update: Any, view: Any, plant: Any, spec: Any, reference: Any, n: int, seed: int,
                     pi_gains: Optional[dict] = None) -> float:
    """Mean line return of the deterministic policy (on its PI base where ``pi_gains``) on the
    ``n`` selection episodes of ``seed``."""
    from r2r_toolkit.task import LineTask, local_observation
    from r2r_toolkit.training.baselines import policy_returns
    from r2r_toolkit.training.marl.base import PIBase

    line = LineTask(plant, spec, reference, n_envs=int(n))
    base = None if pi_gains is None else PIBase(pi_gains, spec.error_gain, plant.dt, n, plant.n_sections)

    @torch.no_grad()
    def act(obs: np.ndarray) -> np.ndarray:
        local = torch.from_numpy(local_observation(obs, plant.n_sections))
        a = update.deterministic(view.actor(local)).squeeze(-1)
        return (a if base is None else base.act(local) + a).numpy()

    return float(policy_returns(line, act, np.random.default_rng(seed)).mean())


def _saved_config(run_dir: Path) -> dict:
    from omegaconf import OmegaConf

    from r2r_toolkit.config import to_plain
    from r2r_toolkit.config.algos import MARLOptions
    from r2r_toolkit.config.schema import algo_defaults

    if not (run_dir / CONFIG_FILE).is_file():
        raise MARLConfigError(f"resume={run_dir}: no {CONFIG_FILE} there (not a multi-agent run dir)")
    return to_plain(OmegaConf.merge({"algo": algo_defaults(MARLOptions)}, OmegaConf.load(run_dir / CONFIG_FILE)))


def _write_curve(path: Path, rows: list) -> None:
    import csv
    import io

    if not rows:
        return
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def train(cfg: Any, run_dir: Any) -> dict:
    """Train a multi-agent learner (``cfg.resume``: continue its run) and write its run folder.

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    from omegaconf import OmegaConf

    from r2r_toolkit.config import task_from_cfg, to_plain
    from r2r_toolkit.training.baselines import selection_returns
    from r2r_toolkit.training.curriculum import curriculum_phases
    from r2r_toolkit.training.marl.lines import Phases, make_rollers
    from r2r_toolkit.training.marl.policy import Views, save_policy
    from r2r_toolkit.training.safe_state import dumps_state, load_state

    cfg = to_plain(cfg)
    state = None
    if cfg.get("resume"):
        run_dir = Path(str(cfg["resume"]))
        cfg = _saved_config(run_dir)
        ck = resume_point(run_dir)
        if ck is None:
            raise MARLConfigError(f"resume={run_dir}: no checkpoint in {run_dir / CHECKPOINTS}")
        state = load_state(ck)
    o = dict(cfg["algo"])
    check_options(o)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if state is None:
        atomic_write_bytes(run_dir / CONFIG_FILE, OmegaConf.to_yaml(OmegaConf.create(cfg)).encode())
    seed, spec = int(cfg["seed"]), task_from_cfg(cfg["task"])
    plants = plant_mix(cfg)
    torch.set_num_threads(int(o["torch_threads"]))
    gen = torch.Generator().manual_seed(seed)
    env_rng = np.random.default_rng(seed)
    total = int(o["total_timesteps"])
    phase_list = curriculum_phases(cfg, spec)
    if not phase_list:
        raise MARLConfigError("curriculum: a multi-agent run needs a curriculum (e.g. curriculum=three_phase)")
    phases = Phases(phase_list, total)
    central = o["critic"] == "central"
    views = [Views(spec, p.n_sections, o["obs_transform"]["tension_error"], o["obs_transform"]["velocity_error"],
                   central, bool(o["anchor"])) for p in plants]
    groups = 1 if o["sharing"] == "shared" else plants[0].n_sections
    lines = [make_rollers(o["env_backend"], p, spec, phases.reference(0), int(o["num_lines"]), float(o["local_ratio"]),
                          env_rng) for p in plants]
    gains = None
    if o["base"] == "pi":  # the learner's action is a residual on each roller's PI loop
        from r2r_toolkit.training.marl.base import BasedLines, PIBase, pi_gains

        gains = pi_gains()
        lines = [BasedLines(ln, PIBase(gains, spec.error_gain, p.dt, ln.num_lines, p.n_sections))
                 for ln, p in zip(lines, plants, strict=True)]
    update = update_class(o)(o, views, groups, _reward_fn(o), gen)
    eval_plant, eval_view, final_ref = plants[0], views[0], phase_list[-1][1]
    eval_seed = seed + int((cfg.get("eval") or {}).get("seed", 100_000))
    n_sel = int(o["selection_episodes"])
    meta = {"algo": o.get("name"), "update": o["update"], "critic": o["critic"], "sharing": o["sharing"],
            "n_sections": eval_plant.n_sections, "local_ratio": float(o["local_ratio"]), "seed": seed,
            "base": o["base"], **({"pi": gains} if gains else {})}
    if state is None:
        base = selection_returns(eval_plant, spec, final_ref, n_sel, np.random.default_rng(eval_seed), BASELINES)
        done, rows, best, wall0 = 0, [], None, 0.0
        next_eval, next_ckpt = int(o["eval_every"]), int(o["checkpoint_every"])
    else:
        update.load_state_dict(state["learner"])
        for ln, s in zip(lines, state["lines"], strict=True):
            ln.load_state_dict(s)
        env_rng.bit_generator.state = state["env_rng"].bit_generator.state
        for ln in lines:
            ln.rng = env_rng
        gen.set_state(state["torch_gen"])
        done, rows, best, wall0 = int(state["done"]), list(state["rows"]), state["best"], float(state["wall"])
        next_eval, next_ckpt, base = int(state["next_eval"]), int(state["next_ckpt"]), dict(state["baselines"])
        phases.current = int(state["phase"])
        for ln in lines:
            ln.set_reference(phases.reference())
        print(f"[resume] {run_dir} from {done} of {total} line steps", file=sys.stderr, flush=True)

    def save(name: str, extra: dict) -> None:
        save_policy(run_dir / POLICY_FILES[name], update.policy_mlp(), update.squash, eval_view.local_tf,
                    {**meta, **extra}, spec.error_gain if eval_view.anchored else None)

    def checkpoint() -> None:
        tree = {"learner": update.state_dict(), "lines": [ln.state_dict() for ln in lines], "env_rng": env_rng,
                "torch_gen": gen.get_state(), "done": done, "rows": rows, "best": best, "wall": wall,
                "next_eval": next_eval, "next_ckpt": next_ckpt, "baselines": base, "phase": phases.current}
        atomic_write_bytes(run_dir / CHECKPOINTS / f"step_{done:010d}.npz", dumps_state(tree))
        for old in _checkpoints(run_dir)[KEEP_CHECKPOINTS:]:
            old.unlink(missing_ok=True)

    t0 = time.perf_counter()
    bar = None
    if cfg.get("progress_bar", False):
        from tqdm import tqdm

        bar = tqdm(total=total, initial=done, unit="step", desc=str(o.get("name", "marl")), file=sys.stderr,
                   mininterval=2.0)
    wall = wall0
    while done < total:
        new_ref = phases.advance(done)
        if new_ref is not None:
            for ln in lines:
                ln.set_reference(new_ref)
        step = update.iteration(lines)
        done += step
        if bar is not None:
            bar.update(step)
        wall = wall0 + time.perf_counter() - t0
        if done >= next_eval or done >= total:
            score = selection_return(update, eval_view, eval_plant, spec, final_ref, n_sel, eval_seed, gains)
            rows.append({"timesteps": done, "eval_mean_reward": score,
                         **{f"{b}_eval_reward": base[b] for b in BASELINES}, "phase": phases.current,
                         "wall_s": round(wall, 2), **{k: round(v, 6) for k, v in update.stats.items()}})
            _write_curve(run_dir / CURVE_FILE, rows)
            if best is None or score > best["eval_mean_reward"]:
                best = {"timesteps": done, "eval_mean_reward": score}
                save("best", best)
            while next_eval <= done:
                next_eval += int(o["eval_every"])
        if done >= next_ckpt or done >= total:
            while next_ckpt <= done:
                next_ckpt += int(o["checkpoint_every"])
            checkpoint()
    if bar is not None:
        bar.close()
    save("last", {"timesteps": done})
    summary = {"algo": o.get("name"), "update": o["update"], "critic": o["critic"], "sharing": o["sharing"],
               "env_backend": o["env_backend"], "local_ratio": float(o["local_ratio"]), "seed": seed,
               "lines": [p.n_sections for p in plants], "env_steps": done, "wall_time_s": round(wall, 2),
               "env_steps_per_s": round(done / max(wall, 1e-9), 1), "best": best,
               "selection_baselines": base, "torch_threads": torch.get_num_threads()}
    atomic_write_json(run_dir / SUMMARY_FILE, summary)
    print(json.dumps({k: summary[k] for k in ("algo", "seed", "env_steps", "wall_time_s", "best")}), flush=True)
    return summary
