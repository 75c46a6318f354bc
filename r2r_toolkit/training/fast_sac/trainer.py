"""E independent SAC runs (seeds x curricula) trained in lockstep as one batched computation.

Every run has its own line (a :class:`~r2r_toolkit.task.LineTask` of one env, so each run
follows its own curriculum), its own numpy generators (env resets, warm-up actions) and its own
torch generator (replay indices, policy noise, initial weights), so run e's numbers do not
depend on which other runs share the batch. The schedule is SB3's: ``learning_starts`` uniform
random actions, then one gradient step after each env step once ``t > learning_starts``;
evaluation every ``eval_freq`` steps with ``n_eval_episodes`` deterministic episodes on the
run's current phase; best and last models; checkpoints that resume to the same numbers.

Every evaluation of a run draws the *same* selection episodes (reference draws, steps included,
initial states and noise) from a generator re-seeded with ``seed + eval_seed`` each time: its own
stream, never the test cases' (``conf/case``), so the learning curve and the best-model choice
compare policies, not draws. The tuned LQR and the feed-forward are scored once on those same
episodes (per phase) and written beside the curve (``lqr_eval_reward``, ``feedforward_eval_reward``).

Folder layout::

    <run dir>/config.json, summary.json
    <run dir>/checkpoints/step_<t>/state.npz (JSON plus arrays, never pickle), checkpoints/latest.json
    <run dir>/<run name>/curve.csv, best_model.pt, last_model.pt, summary.json,
                         best_actor.npz, last_actor.npz (numpy export, see save_numpy_actor)
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch

from r2r_toolkit.config.algos import FastSACOptions
from r2r_toolkit.controllers.obs_transform import ObservationTransform, symlog
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import LineTask, TaskSpec
from r2r_toolkit.training.callbacks import CURVE_COLUMNS, write_curve
from r2r_toolkit.training.checkpoint import (
    STATE_FILE,
    atomic_write_bytes,
    atomic_write_json,
    latest_state_checkpoint,
    write_state_checkpoint,
)
from r2r_toolkit.training.curriculum import Curriculum
from r2r_toolkit.training.diagnostics import (
    MC_TAIL,
    EpisodeTerms,
    ScalarLog,
    discounted_returns,
    q_against_return,
    sac_batch_stats,
    write_diagnostics,
)
from r2r_toolkit.training.fast_sac.buffer import ReplayBuffer
from r2r_toolkit.training.fast_sac.nstep import NStepWindow
from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper
from r2r_toolkit.training.safe_state import CheckpointError, load_state

WARMUPS = ("uniform", "gaussian")
REWARD_TRANSFORMS = ("linear", "symlog", "sqrt")
#: the value-rescaling of Pohlen et al. (2018, Ape-X DQfD; MuZero's h): h(x) = sign(x) (sqrt(|x| + 1) - 1) + eps x
SQRT_EPS = 1e-3


def sqrt_transform(x: np.ndarray) -> np.ndarray:
    """``sign(x) (sqrt(|x| + 1) - 1) + 1e-3 x``: slope 1/2 at 0, growing as sqrt(|x|) (on this
    line's quadratic reward, as the tension error itself) far off."""
    return np.sign(x) * (np.sqrt(np.abs(x) + 1.0) - 1.0) + SQRT_EPS * x


@dataclass(frozen=True)
class RunSpec:
    """One run of the batch: a seed and a curriculum."""

    seed: int
    curriculum: Curriculum

    @property
    def name(self) -> str:
        return f"{self.curriculum.name}_s{self.seed}"


@dataclass(frozen=True)
class Schedule:
    """Budget and bookkeeping shared by every run of the batch.

    Parameters
    ----------
    total_timesteps : int
        Env steps per run.
    learning_starts : int
        Uniform random warm-up steps (no update while ``t <= learning_starts``).
    actor_starts : int
        Env steps before the actor and temperature are first updated (the critics alone are
        updated from ``learning_starts`` on: a critic burn-in); at most ``learning_starts``
        means no burn-in (SB3, the paper).
    batch_size, buffer_size : int
    eval_freq, n_eval_episodes : int
        Evaluate every ``eval_freq`` env steps on ``n_eval_episodes`` deterministic episodes.
    eval_seed : int
        Added to each run's seed for its selection episodes' generator, re-seeded at every
        evaluation (the same episodes each time).
    baselines : bool
        Score the tuned LQR and the feed-forward on the selection episodes (curve columns
        ``lqr_eval_reward`` and ``feedforward_eval_reward``).
    eval_on : {"phase", "final"}
        The evaluation episodes' reference distribution: the current phase's (SB3's callback,
        the paper's model selection) or the curriculum's last phase throughout (the distribution
        the policy is trained for, so evaluations, and the best model, compare like with like).
    checkpoint_freq, keep : int
        Env steps between checkpoints (0: none) and how many are kept.
    gradient_steps : int
        Updates after each env step once past the warm-up (the update-to-data ratio; 1: SB3's default).
    n_step : int
        Steps per critic target (:class:`~r2r_toolkit.training.fast_sac.nstep.NStepWindow`; 1: SB3's one-step target).
    """

    total_timesteps: int = FastSACOptions.total_timesteps  # the algo=fast_sac defaults, stated there once
    learning_starts: int = FastSACOptions.learning_starts
    actor_starts: int = FastSACOptions.actor_starts
    batch_size: int = FastSACOptions.batch_size
    buffer_size: int = FastSACOptions.buffer_size
    eval_freq: int = 5_000
    n_eval_episodes: int = 5
    eval_on: str = FastSACOptions.eval_on
    eval_seed: int = 100_000
    baselines: bool = True
    checkpoint_freq: int = 10_000
    keep: int = 2
    gradient_steps: int = FastSACOptions.gradient_steps
    n_step: int = FastSACOptions.n_step


@dataclass(frozen=True)
class LearnerAids:
    """What the learner owns around the SAC update (the paper's run uses none of it).

    Parameters
    ----------
    obs_transform : ObservationTransform or None
        The networks see ``obs_transform(obs)`` (acting, replay, evaluation, saved actors).
    reward_scale : float
        Rewards are multiplied by it before they enter the replay buffer (the task's reward,
        the evaluation returns and the metrics are unchanged).
    reward_transform : {"linear", "symlog", "sqrt"}
        What the critic regresses on: ``reward_scale * r``, ``symlog(reward_scale * r)`` (linear
        where ``|reward_scale * r| << 1``, logarithmic for the quadratic penalties of far-off
        states; see :mod:`r2r_toolkit.controllers.obs_transform`) or :func:`sqrt_transform` of it
        (the square-root value rescaling: far off, it grows as the tension error does, where
        symlog grows as its logarithm).
    warmup : {"uniform", "gaussian"}
        Actions of the ``learning_starts`` warm-up steps: uniform in [-1, 1]^N (SB3, the paper)
        or ``clip(N(0, warmup_std^2))``, residuals around the feed-forward torque.
    warmup_std : float
        Std of the Gaussian warm-up actions (normalised units).
    base : LQRBase or None
        What the learned action is a residual on: None, the feed-forward torque (the paper's), or
        a :class:`~r2r_toolkit.controllers.residual_base.LQRBase` (``algo.base=lqr``): the line
        receives ``clip(a_LQR(s) + residual_scale a, -1, 1)``, the replay holds the learner's ``a``.
    """

    obs_transform: Optional[ObservationTransform] = None
    reward_scale: float = FastSACOptions.reward_scale  # the algo=fast_sac defaults, stated there once
    reward_transform: str = FastSACOptions.reward_transform
    warmup: str = FastSACOptions.warmup
    warmup_std: float = FastSACOptions.warmup_std
    base: Optional[Any] = None

    def __post_init__(self) -> None:
        if self.reward_transform not in REWARD_TRANSFORMS:
            raise ValueError(f"reward_transform={self.reward_transform!r}: allowed {', '.join(REWARD_TRANSFORMS)}")
        if self.warmup not in WARMUPS:
            raise ValueError(f"warmup={self.warmup!r}: allowed {', '.join(WARMUPS)}")
        if not (np.isfinite(self.reward_scale) and self.reward_scale > 0):
            raise ValueError(f"reward_scale={self.reward_scale}: must be a positive number")
        if not (np.isfinite(self.warmup_std) and self.warmup_std > 0):
            raise ValueError(f"warmup_std={self.warmup_std}: must be a positive number")


def save_actor(path: Path, sac: BatchedSAC, run: int, extra: Optional[dict] = None,
               transform: Optional[ObservationTransform] = None, base: Optional[Any] = None) -> Path:
    """Atomically write run ``run``'s deterministic actor (``tanh(mean)``) as a torch file."""
    hp = sac.hp
    payload = {"format": "r2r_fast_sac_actor/1", "obs_dim": hp.obs_dim, "act_dim": hp.act_dim,
               "net_arch": list(hp.net_arch), "activation": hp.activation,
               "layers": sac.run_actor(run), **(extra or {})}
    if transform is not None:
        payload["obs_transform"] = {k: torch.from_numpy(v) for k, v in transform.arrays().items()}
    if hp.anchor is not None:
        payload["anchor"] = [list(a) for a in hp.anchor]
    if base is not None:
        payload["base"] = {"name": base.name, "settings": dict(base.settings), "residual_scale": base.residual_scale}
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write_bytes(path, buf.getvalue())


def save_numpy_actor(path: Path, sac: BatchedSAC, run: int,
                     transform: Optional[ObservationTransform] = None, base: Optional[Any] = None) -> Path:
    """Atomically write run ``run``'s deterministic actor in the ``actor.npz`` format of
    :class:`r2r_toolkit.training.export.NumpyActor` (``W_i`` (in, out), ``b_i``, ``n_layers``,
    ``activation``; the last layer is the mean head only; ``obs_scale``/``obs_symlog`` where the
    learner transforms its observations; ``base``/``base_settings`` for a residual on an LQR)."""
    hp = sac.hp
    layers = sac.run_actor(run)
    names = {"elu": "ELU", "relu": "ReLU", "tanh": "Tanh"}
    arrays = {"activation": np.asarray(names[hp.activation]), "n_layers": np.asarray(len(layers))}
    for i, (w, b) in enumerate(layers):
        if i == len(layers) - 1:
            w, b = w[:, :hp.act_dim], b[:hp.act_dim]
        arrays[f"W{i}"], arrays[f"b{i}"] = w.numpy().astype(np.float32), b.numpy().astype(np.float32)
    if transform is not None:
        arrays.update(transform.arrays())
    if hp.anchor is not None:
        for key, idx in zip(("anchor_src", "anchor_dst", "anchor_zero"), hp.anchor, strict=True):
            arrays[key] = np.asarray(idx, dtype=np.int64)
    if base is not None:
        arrays.update(base.arrays())
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


class FastSACTrainer:
    """Train ``runs`` in lockstep on one plant and task.

    Parameters
    ----------
    runs : sequence of RunSpec
    plant : PlantParams
    spec : TaskSpec
    hp : SACHyper or None
        Update hyper-parameters; ``obs_dim``/``act_dim`` are filled in from the plant when None.
    schedule : Schedule
    out_dir : path or None
        Where artefacts go; ``None`` writes nothing (tests, benchmarks).
    verbose : int
    aids : LearnerAids
        Observation transform, reward scale and warm-up policy (defaults: the paper's run).
    hp_kwargs : dict
        Used to build ``hp`` when it is None.
    """

    def __init__(self, runs: Sequence[RunSpec], plant: PlantParams, spec: TaskSpec,
                 hp: Optional[SACHyper] = None, schedule: Schedule = Schedule(),
                 out_dir: Optional[Path] = None, verbose: int = 1, aids: LearnerAids = LearnerAids(),
                 **hp_kwargs: Any):
        if not runs:
            raise ValueError("runs=[]: need at least one run")
        for r in runs:
            r.curriculum.validate(spec.reward.tension_bounds)
        self.runs, self.plant, self.spec, self.sched = list(runs), plant, spec, schedule
        self.E = E = len(self.runs)
        self.out = Path(out_dir) if out_dir is not None else None
        self.verbose = verbose
        self.aids = aids
        self.base = aids.base
        tf = aids.obs_transform
        self._tf = None if tf is None or tf.is_identity else tf
        first = [r.curriculum.phases[0].reference for r in self.runs]
        self.lines = [LineTask(plant, spec, first[e], n_envs=1) for e in range(E)]
        self.eval_lines = [LineTask(plant, spec, first[e], n_envs=schedule.n_eval_episodes) for e in range(E)]
        n, obs_dim = plant.n_sections, self.lines[0].obs_size
        if hp is None:
            hp = SACHyper(obs_dim=obs_dim, act_dim=n, **hp_kwargs)
        if (hp.obs_dim, hp.act_dim) != (obs_dim, n):
            raise ValueError(f"hp obs_dim/act_dim=({hp.obs_dim}, {hp.act_dim}): the plant needs ({obs_dim}, {n})")
        self.n, self.obs_dim = n, obs_dim
        seqs = [np.random.SeedSequence(r.seed).spawn(3) for r in self.runs]
        self.env_rng = [np.random.default_rng(s[0]) for s in seqs]
        self.act_rng = [np.random.default_rng(s[1]) for s in seqs]
        self.gen = [torch.Generator().manual_seed(int(s[2].generate_state(1, np.uint64)[0] >> 1)) for s in seqs]
        # the instruments draw their replay batches from generators of their own (training numbers unchanged)
        self.diag_gen = [torch.Generator().manual_seed(int(r.seed) + 7_919) for r in self.runs]
        self.terms = EpisodeTerms(spec.reward, E)
        self.diags: list[list[dict]] = [[] for _ in range(E)]
        self._tb: dict[int, ScalarLog] = {}
        self.sac = BatchedSAC(E, hp, generators=self.gen)
        self.buffer = ReplayBuffer(E, min(schedule.buffer_size, schedule.total_timesteps), obs_dim, n,
                                   schedule.batch_size)
        self.nstep = (NStepWindow(E, schedule.n_step, hp.gamma, obs_dim, n) if schedule.n_step > 1 else None)
        self.t = 0
        self.phase = [0] * E
        self.curves: list[list[dict]] = [[] for _ in range(E)]
        self.best = [-np.inf] * E
        self.best_t = [-1] * E
        self.wall_offset = 0.0
        self.line_scale: list[Optional[dict]] = [None] * E  # each run's simulated-line factors (line randomisation)
        self.obs = np.concatenate([self._reset_line(e) for e in range(E)])
        self._eps_act = torch.zeros(E, 1, n)
        self._eps = torch.zeros(E, 2, schedule.batch_size, n)  # contiguous per run: same draws for any E
        self.last_losses: Optional[dict] = None
        self._baseline_cache: dict = {}

    # ------------------------------------------------------------------ pieces
    def _set_phases(self) -> None:
        p = self.t / self.sched.total_timesteps
        for e, r in enumerate(self.runs):
            i = r.curriculum.phase_index(p)
            if i != self.phase[e] or self.t == 0:
                ref = r.curriculum.phases[i].reference
                self.lines[e].set_reference(ref)
                self.eval_lines[e].set_reference(ref if self.sched.eval_on == "phase"
                                                 else r.curriculum.phases[-1].reference)
                if i != self.phase[e] and self.verbose:
                    print(f"[fast_sac] {r.name} step {self.t}: phase {i + 1}/{len(r.curriculum.phases)}", flush=True)
                self.phase[e] = i

    def _reset_line(self, e: int) -> np.ndarray:
        """Start run ``e``'s next training episode: on a newly drawn line where its curriculum
        randomises the line (the selection episodes keep the design line)."""
        rand = self.runs[e].curriculum.line
        if rand is not None:
            self.line_scale[e] = rand.sample(self.env_rng[e], self.n)
            self._apply_line(e)
        return self.lines[e].reset(self.env_rng[e])

    def _apply_line(self, e: int) -> None:
        from r2r_toolkit.task.mismatch import simulated_line

        self.lines[e].set_line(simulated_line(self.plant, self.line_scale[e]))

    def _actions(self) -> np.ndarray:
        E, n = self.E, self.n
        if self.t < self.sched.learning_starts:
            if self.aids.warmup == "gaussian":
                sd = self.aids.warmup_std
                return np.stack([np.clip(sd * self.act_rng[e].standard_normal(n), -1.0, 1.0)
                                 for e in range(E)]).astype(np.float32)
            return np.stack([self.act_rng[e].uniform(-1.0, 1.0, n) for e in range(E)]).astype(np.float32)
        for e in range(E):
            torch.randn(1, n, generator=self.gen[e], out=self._eps_act[e])
        obs = torch.from_numpy(self._view(self.obs)).view(E, 1, -1)
        return self.sac.act(obs, self._eps_act).view(E, n).numpy()

    def learner_reward(self, rew: np.ndarray) -> np.ndarray:
        """The reward the critic regresses on (:class:`LearnerAids`); float32."""
        a = self.aids
        if a.reward_transform == "symlog":
            return symlog(rew.astype(np.float64) * a.reward_scale).astype(np.float32)
        if a.reward_transform == "sqrt":
            return sqrt_transform(rew.astype(np.float64) * a.reward_scale).astype(np.float32)
        if a.reward_scale != 1.0:
            return (rew * np.float32(a.reward_scale)).astype(np.float32)
        return rew

    def _line_action(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        """What the lines receive for learner actions ``act`` (..., N) at task observations ``obs``
        (..., 7N+1): the actions themselves, or ``clip(a_base(obs) + act, -1, 1)`` (:class:`LearnerAids`)."""
        act = np.asarray(act, dtype=np.float64)
        return act if self.base is None else self.base.combine(obs, act)

    def _view(self, obs: np.ndarray) -> np.ndarray:
        """What the networks see of task observations (the learner's transform, if any)."""
        return obs if self._tf is None else self._tf(obs)

    def _update(self) -> None:
        b = self.buffer.sample(self.gen)
        for e in range(self.E):
            torch.randn(2, self.sched.batch_size, self.n, generator=self.gen[e], out=self._eps[e])
        self.last_losses = self.sac.update(b["obs"], b["action"], b["reward"], b["next_obs"], b["done"],
                                           self._eps.transpose(0, 1), update_actor=self.t > self.sched.actor_starts)

    def env_step(self) -> None:
        """One env step of every run (action, transition into the buffer, resets)."""
        self._set_phases()
        act = self._actions()
        line_act = self._line_action(self.obs, act)
        nxt = np.empty_like(self.obs)
        rew, done = np.empty(self.E, np.float32), np.empty(self.E, np.float32)
        finished = np.zeros(self.E, bool)
        for e, line in enumerate(self.lines):
            res = line.step(line_act[e:e + 1])
            nxt[e], rew[e], done[e] = res.obs[0], res.reward[0], float(res.terminated[0])
            finished[e] = bool(res.terminated[0] or res.truncated[0])
            self.terms.add(e, res.terms, bool(res.terminated[0]), bool(finished[e]))
            if finished[e]:
                self.obs[e] = self._reset_line(e)[0]
            else:
                self.obs[e] = res.obs[0]
        row = (self._view(self._last_obs), act, self.learner_reward(rew), self._view(nxt), done)
        if self.nstep is not None:
            row = self.nstep.push(*row, finished)
        if row is not None:
            self.buffer.add(*(torch.from_numpy(np.ascontiguousarray(x, np.float32)) for x in row))
        self.t += 1

    def step(self) -> None:
        """One env step and, after the warm-up, one gradient step of every run."""
        self._last_obs = self.obs.copy()
        self.env_step()
        if self.t > self.sched.learning_starts:
            for _ in range(self.sched.gradient_steps):
                self._update()

    def evaluate(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std (E,) of the deterministic return over ``n_eval_episodes`` per run.

        Also keeps, in ``self.last_q_check``, each run's mean Q(s, a) over the episodes' states
        against the discounted return collected from them (see :mod:`..diagnostics`).
        """
        E, m, K = self.E, self.sched.n_eval_episodes, self.spec.max_steps
        obs = np.stack([self.eval_lines[e].reset(self.selection_rng(e)) for e in range(E)])
        ret, alive = np.zeros((E, m)), np.ones((E, m), bool)
        rews, alives = np.zeros((K, E, m)), np.zeros((K, E, m), bool)
        n_q = max(K - MC_TAIL, 1)
        q_in = np.zeros((n_q, E, m, self.obs_dim), np.float32)
        q_act = np.zeros((n_q, E, m, self.n), np.float32)
        for k in range(K):
            view = self._view(obs.astype(np.float32))
            act = self.sac.act(torch.from_numpy(view)).numpy().astype(np.float64)
            if k < n_q:
                q_in[k], q_act[k] = view, act
            alives[k] = alive
            line_act = self._line_action(obs, act)
            for e, line in enumerate(self.eval_lines):
                res = line.step(line_act[e])
                rews[k, e] = np.where(alive[e], res.reward, 0.0)
                ret[e] += rews[k, e]
                alive[e] &= ~(res.terminated | res.truncated)
                obs[e] = res.obs
            if not alive.any():
                break
        G = discounted_returns(rews, alives, self.sac.hp.gamma)
        with torch.no_grad():
            q = self.sac._q(self.sac.critic, torch.from_numpy(q_in.transpose(1, 0, 2, 3).reshape(E, -1, self.obs_dim)),
                            torch.from_numpy(q_act.transpose(1, 0, 2, 3).reshape(E, -1, self.n))).amin(1)
        q = q.numpy().reshape(E, n_q, m).transpose(1, 0, 2) / self.aids.reward_scale
        self.last_q_check = [q_against_return(q[:, e], G[:n_q, e], alives[:n_q, e]) for e in range(E)]
        return ret.mean(1), ret.std(1)

    def selection_rng(self, e: int) -> np.random.Generator:
        """Run ``e``'s selection-episode generator, the same at every evaluation (``seed + eval_seed``)."""
        return np.random.default_rng(self.runs[e].seed + self.sched.eval_seed)

    def baseline_returns(self, e: int) -> dict[str, float]:
        """Mean return of the tuned LQR and of the feed-forward on run ``e``'s selection episodes
        of its current evaluation reference (cached per reference; the references of the run's
        curriculum, so the same numbers on resume)."""
        ref = self.eval_lines[e].reference
        key = (e, id(ref))
        if key not in self._baseline_cache:
            from r2r_toolkit.training.baselines import selection_returns

            self._baseline_cache[key] = selection_returns(self.plant, self.spec, ref, self.sched.n_eval_episodes,
                                                          self.selection_rng(e))
        return self._baseline_cache[key]

    def batch_stats(self) -> list[dict]:
        """Losses, gradient norms, temperature, entropy and std of every run on a fresh replay batch."""
        b = self.buffer.sample(self.diag_gen)
        eps = torch.stack([torch.randn(2, self.sched.batch_size, self.n, generator=g) for g in self.diag_gen], 1)
        return sac_batch_stats(self.sac, b["obs"], b["action"], b["reward"], b["next_obs"], b["done"], eps)

    # ------------------------------------------------------------------ artefacts
    def _run_dir(self, e: int) -> Path:
        assert self.out is not None
        return self.out / self.runs[e].name

    def _record_eval(self, wall: float, rate: float) -> None:
        stats = self.batch_stats() if self.buffer.size else [{} for _ in range(self.E)]
        with self.sac.deployed_actor():
            self._record_eval_deployed(wall, rate, stats)

    def _record_eval_deployed(self, wall: float, rate: float, stats: list[dict]) -> None:
        mean, std = self.evaluate()
        for e in range(self.E):
            diag = {"timesteps": self.t, **stats[e], **self.last_q_check[e], **self.terms.summary(e)}
            self.diags[e].append(diag)
            base = self.baseline_returns(e) if self.sched.baselines else {}
            row = {"timesteps": self.t, "phase": self.phase[e] + 1, "eval_mean_reward": float(mean[e]),
                   "eval_std_reward": float(std[e]), "wall_time_s": wall, "steps_per_s": rate,
                   "lqr_eval_reward": base.get("lqr"), "feedforward_eval_reward": base.get("feedforward")}
            self.curves[e].append(row)
            better = mean[e] > self.best[e]
            if better:
                self.best[e], self.best_t[e] = float(mean[e]), self.t
            if self.out is not None:
                d = self._run_dir(e)
                write_curve(d / "curve.csv", self.curves[e])
                write_diagnostics(d / "diagnostics.csv", self.diags[e])
                if e not in self._tb:
                    self._tb[e] = ScalarLog(d / "tb")
                self._tb[e].add({"eval/mean_reward": float(mean[e]), "curriculum/phase": self.phase[e] + 1}, self.t,
                                prefix="")
                self._tb[e].add(diag, self.t)
                if better:
                    save_actor(d / "best_model.pt", self.sac, e, {"timesteps": self.t, "eval_mean_reward": float(mean[e])},
                               self._tf, self.base)
                    save_numpy_actor(d / "best_actor.npz", self.sac, e, self._tf, self.base)
        if self.verbose:
            print(f"[fast_sac] step {self.t}: eval " + ", ".join(f"{m:.3f}" for m in mean), flush=True)

    def state(self) -> dict:
        """Everything needed to continue with identical numbers."""
        return {"t": self.t, "sac": self.sac.state_dict(), "buffer": self.buffer.state_dict(),
                "gen": [g.get_state() for g in self.gen], "lines": [x.state() for x in self.lines],
                "eval_lines": [x.state() for x in self.eval_lines],
                "env_rng": self.env_rng, "act_rng": self.act_rng,
                "obs": self.obs.copy(), "phase": list(self.phase), "curves": self.curves, "best": self.best,
                "diags": self.diags, "terms": self.terms.state(), "diag_gen": [g.get_state() for g in self.diag_gen],
                "best_t": self.best_t, "wall": self.wall_offset, "total_timesteps": self.sched.total_timesteps,
                "line_scale": [{} if x is None else x for x in self.line_scale],
                **({"nstep": self.nstep.state_dict()} if self.nstep is not None else {})}

    def load_state(self, d: dict) -> None:
        if int(d["total_timesteps"]) != self.sched.total_timesteps:
            raise ValueError(f"checkpoint total_timesteps={d['total_timesteps']} != {self.sched.total_timesteps}")
        self.t = int(d["t"])
        self.sac.load_state_dict(d["sac"])
        self.buffer.load_state_dict(d["buffer"])
        for g, s in zip(self.gen, d["gen"], strict=True):
            g.set_state(s)
        self.env_rng, self.act_rng = d["env_rng"], d["act_rng"]  # (older states' eval_rng: unused)
        self.obs, self.phase, self.curves = d["obs"], list(d["phase"]), d["curves"]
        for e, r in enumerate(self.runs):  # each line runs its phase's reference (as _set_phases set it)
            ref = r.curriculum.phases[self.phase[e]].reference
            self.lines[e].set_reference(ref)
            self.eval_lines[e].set_reference(ref if self.sched.eval_on == "phase" else r.curriculum.phases[-1].reference)
            self.lines[e].load_state(d["lines"][e])
            if d.get("line_scale") and d["line_scale"][e]:
                self.line_scale[e] = dict(d["line_scale"][e])
                self._apply_line(e)
            self.eval_lines[e].load_state(d["eval_lines"][e])
        self.best, self.best_t, self.wall_offset = list(d["best"]), list(d["best_t"]), float(d["wall"])
        if self.nstep is not None:
            self.nstep.load_state_dict(d["nstep"])
        if "diags" in d:
            self.diags = d["diags"]
            self.terms.load_state(d["terms"])
            for g, st in zip(self.diag_gen, d["diag_gen"], strict=True):
                g.set_state(st)

    def save_checkpoint(self) -> Path:
        """Write ``checkpoints/step_<t>/state.npz``, then ``latest.json``; keep the newest ``keep``."""
        assert self.out is not None
        return write_state_checkpoint(self.out, "step", self.t, self.state(), self.sched.keep)

    def resume(self) -> bool:
        """Load the latest complete checkpoint under ``out_dir``; False when there is none.

        The state is JSON plus arrays (never unpickled); the folder ``latest.json`` names must
        resolve inside ``checkpoints/`` (else :class:`CheckpointError`).
        """
        folder = None if self.out is None else latest_state_checkpoint(self.out)
        if folder is None:
            return False
        state = load_state(folder / STATE_FILE)
        try:
            self.load_state(state)
        except (KeyError, TypeError, IndexError, AttributeError) as err:
            raise CheckpointError(f"{folder / STATE_FILE}: not a fast SAC state ({type(err).__name__}: {err})") from None
        return True

    # ------------------------------------------------------------------ the loop
    def train(self) -> list[dict]:
        """Run to ``total_timesteps``; return one summary per run."""
        s = self.sched
        t0, t_mark, w_mark = time.perf_counter(), self.t, time.perf_counter()
        while self.t < s.total_timesteps:
            self.step()
            if s.eval_freq and self.t % s.eval_freq == 0:
                now = time.perf_counter()
                rate = (self.t - t_mark) / max(now - w_mark, 1e-9)
                self._record_eval(self.wall_offset + now - t0, rate)
                t_mark, w_mark = self.t, time.perf_counter()
            if self.out is not None and s.checkpoint_freq and self.t % s.checkpoint_freq == 0:
                self.wall_offset += time.perf_counter() - t0
                t0 = time.perf_counter()
                self.save_checkpoint()
        self.wall_offset += time.perf_counter() - t0
        summaries = []
        for e, r in enumerate(self.runs):
            summ = {"run": r.name, "seed": r.seed, "curriculum": r.curriculum.name, "timesteps": self.t,
                    "best_timesteps": self.best_t[e], "best_eval_mean_reward": self.best[e],
                    "last_eval_mean_reward": self.curves[e][-1]["eval_mean_reward"] if self.curves[e] else None,
                    "wall_time_s": self.wall_offset, "n_runs_in_batch": self.E, "bf16": bool(self.sac.hp.bf16)}
            summaries.append(summ)
            if self.out is not None:
                with self.sac.deployed_actor():
                    save_actor(self._run_dir(e) / "last_model.pt", self.sac, e, {"timesteps": self.t}, self._tf, self.base)
                    save_numpy_actor(self._run_dir(e) / "last_actor.npz", self.sac, e, self._tf, self.base)
                atomic_write_json(self._run_dir(e) / "summary.json", summ)
        if self.out is not None:
            atomic_write_json(self.out / "summary.json", {"runs": summaries, "columns": list(CURVE_COLUMNS)})
        for log in self._tb.values():
            log.close()
        return summaries
