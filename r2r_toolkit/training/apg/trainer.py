"""Analytic policy gradients: whole episodes rolled out through the differentiable line.

Each iteration rolls ``num_envs`` episodes of the training curriculum out on
:class:`~r2r_toolkit.envs.torch_line.TorchLineTask` (the plant core, the action path and the
reward of the task, in torch) with the actor in the loop, and takes one Adam step on the exact
gradient of the episodes' objective with respect to the actor's weights (back-propagation through
time over the whole episode, the process noise a fixed input of each draw). Nothing is learned
about the line: the gradient is the simulator's. This is the family of Freeman et al. 2021
(Brax's APG) and Xu et al. 2022 (SHAC, without its critic: an episode here is 500 steps, short
enough to differentiate whole).

The objective (``objective``):

- ``return``: the mean episode return, the task's objective as it is;
- ``log_cost`` (the default): the mean of ``log(R_max - R + c)`` over the episodes (c: ``log_cost_offset``, 1e-3), ``R_max``
  the largest return an episode can have (every step a success, no penalty). Its gradient is each
  episode's gradient divided by that episode's own shortfall, so a reference-step episode
  (shortfall ~1e3) and a nominal one (~1e-2) pull with the weight of their relative gains; with the
  plain return the step episodes outweigh the nominal ones 1e5 to 1 and the nominal precision is
  never learned (docs/apg.md shows both).

Selection is on fixed episodes of the final phase from their own seed stream (``seed + eval.seed``),
the same at every evaluation, with the tuned LQR and the feed-forward scored on the same episodes.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from r2r_toolkit.config.algos import APGOptions
from r2r_toolkit.controllers.obs_transform import ObservationTransform
from r2r_toolkit.envs.torch_line import TorchLineTask
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.plant.dynamics import Coefficients, coefficients
from r2r_toolkit.task import TaskSpec
from r2r_toolkit.task.reward import max_return
from r2r_toolkit.training.apg.policy import AnchoredActor
from r2r_toolkit.training.callbacks import CURVE_COLUMNS, write_curve
from r2r_toolkit.training.checkpoint import (
    STATE_FILE,
    atomic_write_bytes,
    atomic_write_json,
    latest_state_checkpoint,
    write_state_checkpoint,
)
from r2r_toolkit.training.curriculum import Curriculum

OBJECTIVES = ("log_cost", "return")
SELECT_ON = ("objective", "return", "training")
_OPTIONS = APGOptions()  # the defaults, stated once (r2r_toolkit/config/algos.py)


@dataclass(frozen=True)
class APGSettings:
    """What an APG run is (its ``algo`` node, read by :func:`r2r_toolkit.training.apg.run.settings_from_cfg`).

    Parameters
    ----------
    seed : int
        Initial weights (torch) and training episodes (numpy) of the run.
    iterations : int
        Gradient steps; each rolls ``num_envs`` whole episodes.
    num_envs : int
    learning_rate, final_learning_rate : float
        Adam's step size at the first and the last iteration (cosine between them).
    objective : str
        One of :data:`OBJECTIVES`.
    log_cost_offset : float
        c of ``log_cost``, ``mean log(R_max - R + c)`` (:func:`episode_objective`): from the log of
        each episode's shortfall (c small against every shortfall) toward the plain return (c large).
    log_cost_offset_final : float or None
        c at the last iteration: c moves geometrically from ``log_cost_offset`` (iteration 0) to it,
        and the selection scores every evaluation with it; None: c stays ``log_cost_offset``.
    grad_clip : float
        Global gradient-norm clip; 0: none.
    net_arch : tuple of int
    out_scale, out_gain : float
        The actor's output layer initialisation and action gain (:class:`AnchoredActor`).
    linear_path : bool
        The actor's linear feedback path (:class:`AnchoredActor`).
    linear_tension_error, linear_velocity_error : float or None
        Units [N], [m/s] of the errors the linear path multiplies; None: the networks' units.
        Adam moves a weight by about its step size per update whatever the gradient's scale, so
        in 100 updates of 1e-2 to 1e-3 no weight moves by more than about 0.5: the unit is what
        lets the path's gain per newton grow to the reward-optimal one (docs/apg.md).
    tension_error, velocity_error : float or None
        Units of the networks' symlog error features [N], [m/s].
    keep : tuple of str or None
        The observation blocks the networks see (the others reach them as 0); None: all.
    bptt_window : int or None
        Back-propagate through windows of this many steps (the state is cut from the graph
        between them; every reward still counts); None: the whole episode.
    polyak : float
        In [0, 1): after every update the deployed actor becomes ``polyak * deployed + (1 - polyak)
        * iterate``, weight by weight; it is the one evaluated, selected and saved (0: the
        iterate itself). The rollouts that train are the iterate's.
    grad_decay : float
        In (0, 1]: the gradient reaching the line's state is multiplied by it at every step back
        in time, so a reward k steps later reaches an action with weight ``grad_decay**k`` (a soft
        horizon of about ``1 / (1 - grad_decay)`` steps; 1: the exact gradient).
    state_grad_clip : float or None
        At every step back in time, each episode's gradient with respect to its line's state
        (tensions per T_range, velocities per v_range, filter states as they are) is clipped to this
        norm; None: never. Where a line's closed loop is stable the gradient stays below it and
        is exact; where it grows through time (an unstable or chattering loop on a randomised
        line) it is cut in that episode alone.
    backtracking : int
        0: every step is Adam's. Above 0: after Adam's step the iteration's own episodes (the same
        lines, references and noise) are rolled out again without gradient; while their objective is
        worse than before the step, the step is halved, at most this many times, and a step still
        worse after them is undone. A line whose closed loop the step makes unstable is caught
        before the next gradient has to pass through it (docs/apg.md, "Line randomisation").
    tension_abs_weight, tension_abs_deadband : float
        k [N] and d [N]: the training rollouts (not the selection's) add
        ``-scale w_T k mean_i max(|T_i - T_ref,i| - d, 0)`` to every step's reward, a penalty on the
        absolute tension error that the reward (squared errors) weighs little against a large one
        elsewhere on the line; errors below d (the regulation at a constant reference) add nothing.
        0: the reward alone. The curve, the selection and every score stay the reward's.
    tension_abs_step_weight : float
        In that term, the sections whose tension reference changes during the episode count this
        many times (1: every section alike; the mean stays over the N sections).
    velocity_weight_scale : float
        m > 0: the training rollouts (as for the absolute term, not the curve's) weigh the reward's
        velocity term ``scale w_v mean_i (v_i - v_ref,i)^2`` m times; 1: the reward's own. A damping
        of the rollers' speeds that the LQ analysis of the mismatched lines asks for (docs/apg.md,
        eleventh round): on the reward-weighted LQR, m = 64 lowers the line MAE on every mismatch
        case while the nominal reward stays above the tuned LQR's.
    init_actor : str or None
        An actor ``.npz`` (:meth:`AnchoredActor.numpy_weights`, e.g. a run's ``last_actor.npz``) of
        the same architecture: the first policy starts from it instead of the feed-forward.
    select_on : str
        What the best model maximises on the selection episodes: ``objective`` (the negated training
        objective of their paper's-reward returns, for ``log_cost`` each episode by its relative
        shortfall), ``return`` (their mean return, dominated by the episodes with a reference step)
        or ``training`` (the negated training objective of their returns with the
        ``tension_abs_weight`` and ``velocity_weight_scale`` terms, the very objective the run descends). The curve's
        ``eval_mean_reward`` is the paper's reward in every case.
    eval_every, selection_episodes, eval_seed : int
        Iterations between evaluations; fixed selection episodes; their stream's offset from ``seed``.
    baselines : bool
        Score the LQR and the feed-forward on the selection episodes (curve columns).
    checkpoint_every, keep_checkpoints : int
        Iterations between checkpoints; checkpoints kept.
    """

    seed: int
    iterations: int
    num_envs: int = _OPTIONS.num_envs
    learning_rate: float = _OPTIONS.learning_rate
    final_learning_rate: float = _OPTIONS.final_learning_rate
    objective: str = _OPTIONS.objective
    log_cost_offset: float = _OPTIONS.log_cost_offset
    log_cost_offset_final: Optional[float] = _OPTIONS.log_cost_offset_final
    grad_clip: float = _OPTIONS.grad_clip
    net_arch: tuple[int, ...] = tuple(_OPTIONS.net_arch)
    out_scale: float = _OPTIONS.out_scale
    out_gain: float = _OPTIONS.out_gain
    linear_path: bool = _OPTIONS.linear_path
    linear_tension_error: Optional[float] = _OPTIONS.linear_units.tension_error
    linear_velocity_error: Optional[float] = _OPTIONS.linear_units.velocity_error
    tension_error: Optional[float] = _OPTIONS.obs_transform.tension_error
    velocity_error: Optional[float] = _OPTIONS.obs_transform.velocity_error
    keep: Optional[tuple[str, ...]] = None
    bptt_window: Optional[int] = _OPTIONS.bptt_window
    grad_decay: float = _OPTIONS.grad_decay
    state_grad_clip: Optional[float] = _OPTIONS.state_grad_clip
    backtracking: int = _OPTIONS.backtracking
    tension_abs_weight: float = _OPTIONS.tension_abs_weight
    tension_abs_deadband: float = _OPTIONS.tension_abs_deadband
    tension_abs_step_weight: float = _OPTIONS.tension_abs_step_weight
    velocity_weight_scale: float = _OPTIONS.velocity_weight_scale
    polyak: float = _OPTIONS.polyak
    init_actor: Optional[str] = _OPTIONS.init_actor
    select_on: str = _OPTIONS.select_on
    eval_every: int = _OPTIONS.eval_every
    selection_episodes: int = _OPTIONS.selection_episodes
    eval_seed: int = 100_000
    baselines: bool = True
    checkpoint_every: int = _OPTIONS.checkpoint_every
    keep_checkpoints: int = 2


def episode_objective(returns: torch.Tensor, spec: TaskSpec, objective: str,
                      offset: float = _OPTIONS.log_cost_offset) -> torch.Tensor:
    """The loss one iteration descends: ``-mean(R)`` or ``mean(log(R_max - R + c))``.

    ``offset`` is c (``log_cost_offset``): each episode's gradient is divided by its shortfall plus c,
    so episodes whose shortfall is well below c weigh alike, as in the plain return, and those well
    above it by their relative gain."""
    if objective == "return":
        return -returns.mean()
    return torch.log((max_return(spec) + offset - returns).clamp_min(offset)).mean()


def stacked_coefficients(lines: list[PlantParams], like: torch.Tensor) -> Coefficients:
    """Coefficients of Eqs. 1-2 with one row per line, (B, N) tensors (lines may differ)."""
    cs = [coefficients(p, like=like) for p in lines]
    per_element = [f.name for f in dataclasses.fields(Coefficients) if f.name not in ("T_in", "T_out")]
    return Coefficients(T_in=cs[0].T_in, T_out=cs[0].T_out,
                        **{k: torch.stack([getattr(c, k) for c in cs]) for k in per_element})


#: the line's state tensors that carry an episode's graph from step to step
_STATE = ("T", "v", "a_filt", "a_prev_raw")


def _map_state(line: TorchLineTask, fn) -> None:
    """Replace each state tensor of ``line`` by ``fn`` of it (a cut or a gradient scaling)."""
    for name in _STATE:
        setattr(line, name, fn(getattr(line, name)))


class _ScaleGradient(torch.autograd.Function):
    """The identity forward; the gradient times ``scale`` backward."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, scale: float) -> torch.Tensor:
        ctx.scale = scale
        return x.view_as(x)

    @staticmethod
    def backward(ctx, g: torch.Tensor):
        return g * ctx.scale, None


class _ClipStateGradient(torch.autograd.Function):
    """The identity forward on the line's state tensors; backward, each episode's (row's) gradient
    with respect to its state, the tensors scaled by ``ranges`` (so the norm is dimensionless), is
    clipped to norm ``max_norm``. ``stats`` counts the rows seen and clipped and keeps the largest norm."""

    @staticmethod
    def forward(ctx, max_norm: float, ranges: tuple, stats: dict, *state: torch.Tensor):
        ctx.max_norm, ctx.ranges, ctx.stats = max_norm, ranges, stats
        return tuple(t.view_as(t) for t in state)

    @staticmethod
    def backward(ctx, *grads: torch.Tensor):
        sq = None
        for g, r in zip(grads, ctx.ranges, strict=True):
            if g is None:
                continue
            part = ((g * r) ** 2).reshape(g.shape[0], -1).sum(-1)
            sq = part if sq is None else sq + part
        if sq is None:
            return (None, None, None, *grads)
        norm = sq.sqrt()
        factor = (ctx.max_norm / norm.clamp_min(1e-30)).clamp(max=1.0)
        st = ctx.stats
        st["rows"] = st.get("rows", 0) + int(norm.numel())
        st["clipped"] = st.get("clipped", 0) + int((factor < 1.0).sum())
        st["max_norm"] = max(st.get("max_norm", 0.0), float(norm.max()))
        out = tuple(None if g is None else g * factor.reshape(-1, *([1] * (g.dim() - 1))).to(g.dtype) for g in grads)
        return (None, None, None, *out)


class APGTrainer:
    """One APG run: the actor, its optimiser, the training and selection lines, the artefacts.

    Parameters
    ----------
    plant : PlantParams
        The design line (the selection episodes, the observation and the feed-forward).
    spec : TaskSpec
    curriculum : Curriculum
        Its phases switch with progress; its line randomisation draws every training episode's line.
    settings : APGSettings
    out_dir : Path or None
        The run folder (curve, models, checkpoints); None: nothing written.
    verbose : int
    progress_bar : bool
    """

    def __init__(self, plant: PlantParams, spec: TaskSpec, curriculum: Curriculum, settings: APGSettings,
                 out_dir: Optional[Path] = None, verbose: int = 1, progress_bar: bool = False) -> None:
        self.plant, self.spec, self.curriculum, self.s = plant, spec, curriculum, settings
        self.out, self.verbose, self.progress_bar = out_dir, verbose, progress_bar
        n = plant.n_sections
        self.n = n
        self.steps_per_iteration = settings.num_envs * spec.max_steps
        self.actor = self.build_actor(settings, n, spec)
        if settings.init_actor is not None:  # a warm start: not a learner from the feed-forward (summary.json says so)
            with np.load(settings.init_actor) as data:
                self.actor.load_numpy_weights({k: data[k] for k in data.files})
            if verbose:
                print(f"[apg] the first policy is {settings.init_actor}, not the feed-forward", flush=True)
        self.opt = torch.optim.Adam(self.actor.parameters(), lr=settings.learning_rate)
        # the deployed actor: a Polyak average of the iterates (the iterate itself when polyak = 0)
        self.deployed = copy.deepcopy(self.actor) if settings.polyak > 0 else self.actor
        self.line = TorchLineTask(plant, spec, curriculum.phases[0].reference, num_envs=settings.num_envs)
        self.design_c = self.line._c
        self.selection = TorchLineTask(plant, spec, curriculum.phases[-1].reference,
                                       num_envs=settings.selection_episodes)
        self.env_rng = np.random.default_rng(int(settings.seed))
        # state_grad_clip: the state tensors' scales (_STATE order) and what the clip did
        self._state_ranges = (spec.T_range, spec.v_range, 1.0, 1.0)
        self.state_grad_stats: dict = {}
        self.state_grad_rows = self.state_grad_clipped = 0  # over the run (this process)
        self.it, self.phase = 0, 0
        self.curve: list[dict] = []
        self.best, self.best_it = -math.inf, 0  # best selection score (select_on) and its iteration
        self.best_reward = -math.inf  # the best model's mean selection return
        self._last_selection_returns: Optional[torch.Tensor] = None  # of the last evaluate(), (selection_episodes,)
        self.wall_offset = 0.0
        self.skipped = 0  # updates left out for a non-finite gradient
        self.step_fractions: list[float] = []  # backtracking: the share of Adam's step kept, per update (0: undone)
        self.last_ended = 0  # episodes of the last rollout that ended at a hard limit
        self._baselines: Optional[dict] = None
        self._line_phase: Optional[int] = None  # the phase whose reference the training line holds
        self.line_scales: Optional[list[dict]] = None  # the training episodes' line factors (None: the design line)

    @staticmethod
    def build_actor(settings: APGSettings, n: int, spec: TaskSpec) -> AnchoredActor:
        """The run's first actor (the feed-forward), its weights drawn from the run's seed."""
        s = settings
        gen = torch.Generator().manual_seed(int(s.seed))
        transform = ObservationTransform.for_task(spec, n, s.tension_error, s.velocity_error, keep=s.keep)
        actor = AnchoredActor(7 * n + 1, n, s.net_arch, transform, s.out_scale, gen, s.out_gain, s.linear_path)
        if s.linear_path:  # the linear path's units: its own, or the networks'
            lin = ObservationTransform.for_task(
                spec, n, s.tension_error if s.linear_tension_error is None else s.linear_tension_error,
                s.velocity_error if s.linear_velocity_error is None else s.linear_velocity_error, keep=s.keep)
            actor.set_linear_units(lin.scale)
        return actor

    # ------------------------------------------------------------------ schedule
    @property
    def timesteps(self) -> int:
        """Env steps so far (the curve's unit)."""
        return self.it * self.steps_per_iteration

    def learning_rate(self, it: int) -> float:
        """Cosine from ``learning_rate`` (iteration 0) to ``final_learning_rate`` (the last)."""
        s = self.s
        frac = it / max(s.iterations - 1, 1)
        return s.final_learning_rate + 0.5 * (s.learning_rate - s.final_learning_rate) * (1 + math.cos(math.pi * frac))

    def log_cost_offset(self, it: int) -> float:
        """c of iteration ``it``: geometric from ``log_cost_offset`` to ``log_cost_offset_final``."""
        s = self.s
        if s.log_cost_offset_final is None:
            return s.log_cost_offset
        frac = it / max(s.iterations - 1, 1)
        return s.log_cost_offset * (s.log_cost_offset_final / s.log_cost_offset) ** frac

    def _set_phase(self) -> None:
        i = self.curriculum.phase_index(self.it / self.s.iterations)
        if i == self._line_phase:
            return
        if self._line_phase is not None and self.verbose:
            print(f"[apg] iteration {self.it}: phase {i + 1}/{len(self.curriculum.phases)}", flush=True)
        self.phase = self._line_phase = i
        self.line.set_reference(self.curriculum.phases[i].reference)

    def _draw_lines(self) -> None:
        """Each training episode's simulated line (the design line unless the curriculum randomises it)."""
        rand = self.curriculum.line
        if rand is None:
            self.line._c, self.line_scales = self.design_c, None
            return
        from r2r_toolkit.task.mismatch import simulated_line

        self.line_scales = [rand.sample(self.env_rng, self.n) for _ in range(self.s.num_envs)]
        self.line._c = stacked_coefficients([simulated_line(self.plant, sc) for sc in self.line_scales], self.line.T)

    # ------------------------------------------------------------------ rollouts
    def rollout(self, line: TorchLineTask, rng: np.random.Generator, actor: Optional[AnchoredActor] = None,
                training: bool = False) -> torch.Tensor:
        """Returns (B,) of one episode per line under ``actor`` (default: the iterate; differentiable
        when grad is enabled); rewards after a hard-limit termination are not counted. ``training``:
        each step's reward carries the ``tension_abs_weight`` term. The paper's-reward returns of the
        same episodes are kept as ``last_paper_returns`` (without gradient)."""
        actor = self.actor if actor is None else actor
        abs_w = self.s.tension_abs_weight if training else 0.0
        extra_v = (self.s.velocity_weight_scale - 1.0) if training else 0.0  # the velocity term's added share
        shaped = abs_w > 0 or extra_v != 0.0
        r_spec = self.spec.reward
        _map_state(line, torch.Tensor.detach)  # a new graph per episode
        obs = line.reset(rng)
        section_w = None
        if abs_w > 0 and self.s.tension_abs_step_weight != 1.0:  # (B, N): the stepped sections weigh more
            stepped = (line.T_ref.amax(1) - line.T_ref.amin(1)) > 1e-9
            section_w = torch.where(stepped, self.s.tension_abs_step_weight, 1.0).to(line.dtype)
        ret = torch.zeros(line.num_envs, dtype=line.dtype)
        paper = torch.zeros(line.num_envs, dtype=line.dtype)
        alive = torch.ones(line.num_envs, dtype=torch.bool)
        window = self.s.bptt_window
        for k in range(self.spec.max_steps):
            if window and k and k % window == 0 and torch.is_grad_enabled():  # truncated BPTT: cut the graph
                _map_state(line, torch.Tensor.detach)
                obs = line.observation()
            res = line.step(actor(obs))
            reward = res.reward
            if abs_w > 0:  # sqrt(e^2): the error's magnitude, its gradient zero inside the deadband
                err = (res.terms.sq_tension_error + 1e-12).sqrt()
                excess = (err - self.s.tension_abs_deadband).clamp_min(0.0)
                excess = (excess if section_w is None else excess * section_w).mean(-1)
                reward = reward - r_spec.scale * r_spec.w_T * abs_w * excess
            if extra_v != 0.0:
                reward = reward - r_spec.scale * r_spec.w_v * extra_v * res.terms.sq_velocity_error.mean(-1)
            ret = ret + torch.where(alive, reward, torch.zeros_like(reward))
            if shaped:  # the paper's reward apart from the terms (else it is ret itself)
                paper = paper + torch.where(alive, res.reward.detach(), torch.zeros_like(paper))
            ended = alive & res.terminated
            alive = alive & ~res.terminated
            # the next steps see the state through gradient-shaping identities; the observation is
            # then rebuilt from the mapped state, so the graph runs through them
            remapped = False
            if self.s.grad_decay < 1.0 and torch.is_grad_enabled():  # the gradient scaled at every step back
                _map_state(line, lambda t: _ScaleGradient.apply(t, self.s.grad_decay))
                remapped = True
            if self.s.state_grad_clip is not None and torch.is_grad_enabled():  # each episode's, clipped
                clipped = _ClipStateGradient.apply(self.s.state_grad_clip, self._state_ranges, self.state_grad_stats,
                                                   *(getattr(line, name) for name in _STATE))
                for name, t in zip(_STATE, clipped, strict=True):
                    setattr(line, name, t)
                remapped = True
            if bool(ended.any()):
                self._park(line, ~alive)
                obs = line.observation()
            else:
                obs = line.observation() if remapped else res.obs
        self.last_ended = int((~alive).sum())
        self.last_paper_returns = paper if shaped else ret.detach()
        return ret

    @staticmethod
    def _park(line: TorchLineTask, dead: torch.Tensor) -> None:
        """Put lines whose episode ended at a hard limit on their reference, cut from the graph.

        Their later rewards are not counted; parked, their states stay finite, so no inf or NaN
        enters the backward pass (a zero upstream gradient times an infinite local one is NaN)."""
        rows = torch.arange(line.num_envs)
        k = line.k.clamp(max=line.spec.max_steps - 1)
        d = dead[:, None]
        line.T = torch.where(d, line.T_ref[rows, k].detach(), line.T)
        line.v = torch.where(d, line.v_ref[rows, k].detach(), line.v)
        line.a_filt = torch.where(d, torch.zeros_like(line.a_filt), line.a_filt)
        line.a_prev_raw = torch.where(d, torch.zeros_like(line.a_prev_raw), line.a_prev_raw)

    def iteration(self) -> dict[str, float]:
        """One gradient step on ``num_envs`` fresh episodes; its statistics."""
        self._set_phase()
        self._draw_lines()
        lr = self.learning_rate(self.it)
        for g in self.opt.param_groups:
            g["lr"] = lr
        self.state_grad_stats = {}
        episodes = copy.deepcopy(self.env_rng.bit_generator.state) if self.s.backtracking else None
        returns = self.rollout(self.line, self.env_rng, training=True)
        loss = episode_objective(returns, self.spec, self.s.objective, self.log_cost_offset(self.it))
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        params = list(self.actor.parameters())
        norm = torch.nn.utils.clip_grad_norm_(params, self.s.grad_clip if self.s.grad_clip > 0 else math.inf)
        fraction = None
        if torch.isfinite(norm):
            before = [p.detach().clone() for p in params] if episodes is not None else None
            self.opt.step()
            if before is not None:
                ended = self.last_ended
                fraction = self._backtrack(before, float(loss.detach()), episodes)
                self.last_ended = ended
            self._average()
        else:  # a non-finite gradient is never applied (counted in the summary)
            self.skipped += 1
        self.it += 1
        st = self.state_grad_stats
        self.state_grad_rows += st.get("rows", 0)
        self.state_grad_clipped += st.get("clipped", 0)
        return {"loss": float(loss.detach()), "train_mean_return": float(returns.detach().mean()), "grad_norm": float(norm),
                "lr": lr, "ended_at_limit": self.last_ended, "state_grad_max_norm": st.get("max_norm"),
                "state_grad_clipped_fraction": st["clipped"] / st["rows"] if st.get("rows") else None,
                "step_fraction": fraction}

    def _backtrack(self, before: list[torch.Tensor], loss: float, episodes: dict) -> float:
        """Halve the step just taken (from ``before``) until the objective on the same episodes
        (``episodes``: the generator state they were drawn from) is at most ``loss``; undo it when
        ``backtracking`` halvings do not get there. Returns the share of the step kept."""
        params = list(self.actor.parameters())
        step = [p.detach() - b for p, b in zip(params, before, strict=True)]
        fraction = 1.0
        for j in range(self.s.backtracking + 1):
            if j:
                fraction *= 0.5
                with torch.no_grad():
                    for p, b, d in zip(params, before, step, strict=True):
                        p.copy_(b + fraction * d)
            rng = np.random.default_rng()
            rng.bit_generator.state = episodes
            with torch.no_grad():
                ret = self.rollout(self.line, rng, training=True)
            if float(episode_objective(ret, self.spec, self.s.objective, self.log_cost_offset(self.it))) <= loss:
                self.step_fractions.append(fraction)
                return fraction
        with torch.no_grad():
            for p, b in zip(params, before, strict=True):
                p.copy_(b)
        self.step_fractions.append(0.0)
        return 0.0

    @property
    def undone(self) -> int:
        """Steps undone by backtracking (still worse after every halving)."""
        return sum(f == 0.0 for f in self.step_fractions)

    def _average(self) -> None:
        """Move the deployed actor toward the iterate (``polyak``)."""
        if self.deployed is self.actor:
            return
        with torch.no_grad():
            for avg, p in zip(self.deployed.parameters(), self.actor.parameters(), strict=True):
                avg.mul_(self.s.polyak).add_(p, alpha=1.0 - self.s.polyak)

    def evaluate(self) -> tuple[float, float]:
        """Mean and std of the deployed actor's return (the paper's reward) on the fixed selection
        episodes; the returns the selection scores are kept (with the absolute term for ``training``)."""
        with torch.no_grad():
            ret = self.rollout(self.selection, self.selection_rng(), self.deployed,
                               training=self.s.select_on == "training")
        self._last_selection_returns = ret
        paper = self.last_paper_returns
        return float(paper.mean()), float(paper.std())

    def selection_score(self, returns: torch.Tensor) -> float:
        """What the best model maximises over the selection episodes' returns (``select_on``): the
        mean return, or the negated training objective (for ``log_cost``, each episode by its own
        relative shortfall, so the episodes without a step count as much as those with one); for
        ``training`` the returns carry the absolute term, as in training."""
        if self.s.select_on == "return":
            return float(returns.mean())
        return -float(episode_objective(returns, self.spec, self.s.objective, self.log_cost_offset(self.s.iterations - 1)))

    def selection_rng(self) -> np.random.Generator:
        """The selection episodes' generator: the same at every evaluation (``seed + eval_seed``)."""
        return np.random.default_rng(int(self.s.seed) + int(self.s.eval_seed))

    def baseline_returns(self) -> dict[str, float]:
        """The tuned LQR's and the feed-forward's mean return on the selection episodes."""
        if self._baselines is None:
            from r2r_toolkit.training.baselines import selection_returns

            self._baselines = selection_returns(self.plant, self.spec, self.selection.reference,
                                                self.s.selection_episodes, self.selection_rng())
        return self._baselines

    # ------------------------------------------------------------------ artefacts
    def save_actor(self, name: str) -> None:
        if self.out is not None:
            import io

            buf = io.BytesIO()
            np.savez(buf, **self.deployed.numpy_weights())
            atomic_write_bytes(self.out / name, buf.getvalue())

    def _record(self, wall: float, rate: float, stats: dict) -> None:
        mean, std = self.evaluate()
        base = self.baseline_returns() if self.s.baselines else {}
        row = {"timesteps": self.timesteps, "phase": self.phase + 1, "eval_mean_reward": mean, "eval_std_reward": std,
               "wall_time_s": wall, "steps_per_s": rate, "lqr_eval_reward": base.get("lqr"),
               "feedforward_eval_reward": base.get("feedforward")}
        self.curve.append(row)
        score = self.selection_score(self._last_selection_returns)
        row["selection_score"] = score  # kept in the checkpoint's curve (curve.csv has the shared columns)
        if score > self.best:
            self.best, self.best_it, self.best_reward = score, self.it, mean
            self.save_actor("best_actor.npz")
        if self.out is not None:
            write_curve(self.out / "curve.csv", self.curve)
        if self.verbose:
            ref = f" (LQR {base['lqr']:.2f}, feed-forward {base['feedforward']:.2f})" if base else ""
            print(f"[apg] iteration {self.it}/{self.s.iterations}: selection return {mean:.2f}{ref}, "
                  f"train {stats.get('train_mean_return', float('nan')):.2f}", flush=True)

    def state(self) -> dict:
        """Everything needed to continue with identical numbers."""
        averaged = {} if self.deployed is self.actor else {"deployed": dict(self.deployed.state_dict())}
        return {"it": self.it, "actor": dict(self.actor.state_dict()), **averaged, "opt": self.opt.state_dict(),
                "env_rng": self.env_rng, "curve": self.curve, "best": self.best, "best_it": self.best_it,
                "best_reward": self.best_reward,
                "wall": self.wall_offset, "iterations": self.s.iterations, "phase": self.phase,
                "skipped": self.skipped, "step_fractions": list(self.step_fractions)}

    def load_state(self, d: dict) -> None:
        if int(d["iterations"]) != self.s.iterations:
            raise ValueError(f"checkpoint iterations={d['iterations']} != {self.s.iterations}")
        self.it, self.phase = int(d["it"]), int(d["phase"])
        self.actor.load_state_dict(d["actor"])
        if self.deployed is not self.actor:
            self.deployed.load_state_dict(d.get("deployed", d["actor"]))
        self.opt.load_state_dict(d["opt"])
        self.env_rng = d["env_rng"]
        self.curve, self.best, self.best_it = list(d["curve"]), float(d["best"]), int(d["best_it"])
        self.best_reward = float(d.get("best_reward", d["best"]))  # before select_on: the score was the return
        self.wall_offset = float(d["wall"])
        self.skipped = int(d.get("skipped", 0))
        self.step_fractions = [float(x) for x in d.get("step_fractions", [])]

    def save_checkpoint(self) -> Path:
        """Write ``checkpoints/it_<i>/state.npz``, then ``latest.json``; keep the newest ``keep_checkpoints``."""
        assert self.out is not None
        return write_state_checkpoint(self.out, "it", self.it, self.state(), self.s.keep_checkpoints)

    def resume(self) -> bool:
        """Load the latest checkpoint under the run folder; False when there is none."""
        from r2r_toolkit.errors import CheckpointError
        from r2r_toolkit.training.safe_state import load_state

        folder = None if self.out is None else latest_state_checkpoint(self.out)
        if folder is None:
            return False
        try:
            self.load_state(load_state(folder / STATE_FILE))
        except (KeyError, TypeError, IndexError, AttributeError, RuntimeError) as err:
            raise CheckpointError(f"{folder / STATE_FILE}: not an APG state ({type(err).__name__}: {err})") from None
        return True

    # ------------------------------------------------------------------ the loop
    def train(self, until: Optional[int] = None) -> dict:
        """Run to ``iterations`` (``until``: pause at that iteration, checkpointed); the run's summary."""
        s = self.s
        stop = s.iterations if until is None else min(int(until), s.iterations)
        bar = None
        if self.progress_bar:
            from tqdm import tqdm

            bar = tqdm(total=s.iterations, initial=self.it, unit="it", desc="apg", file=sys.stderr, mininterval=2.0)
        if self.it == 0:
            self._record(self.wall_offset, 0.0, {})  # the first actor: the feed-forward
        t0 = w_mark = time.perf_counter()
        it_mark = self.it
        while self.it < stop:
            stats = self.iteration()
            if bar is not None:
                bar.update(1)
                bar.set_postfix(phase=self.phase + 1, ret=f"{stats['train_mean_return']:.1f}")
            if self.it % s.eval_every == 0 or self.it == s.iterations:
                now = time.perf_counter()
                rate = (self.it - it_mark) * self.steps_per_iteration / max(now - w_mark, 1e-9)
                self._record(self.wall_offset + now - t0, rate, stats)
                it_mark, w_mark = self.it, time.perf_counter()
            if self.out is not None and (self.it % s.checkpoint_every == 0 or self.it == stop):
                self.wall_offset += time.perf_counter() - t0
                t0 = time.perf_counter()
                self.save_checkpoint()
        self.wall_offset += time.perf_counter() - t0
        if bar is not None:
            bar.close()
        if self.it < s.iterations:
            return {"seed": s.seed, "iterations": self.it, "paused": True}
        self.save_actor("last_actor.npz")
        last = self.curve[-1]["eval_mean_reward"] if self.curve else None
        summary = {"seed": s.seed, "curriculum": self.curriculum.name, "timesteps": self.timesteps,
                   "iterations": self.it, "best_timesteps": self.best_it * self.steps_per_iteration,
                   "best_eval_mean_reward": self.best_reward, "last_eval_mean_reward": last,
                   "select_on": self.s.select_on, "best_selection_score": self.best,
                   "init_actor": self.s.init_actor,
                   "wall_time_s": self.wall_offset, "skipped_updates": self.skipped,
                   "undone_updates": self.undone if self.s.backtracking else None,
                   "mean_step_fraction": (float(np.mean(self.step_fractions))
                                          if self.s.backtracking and self.step_fractions else None),
                   "state_grad_clipped_fraction": (self.state_grad_clipped / self.state_grad_rows
                                                   if self.state_grad_rows else None), "columns": list(CURVE_COLUMNS)}
        if self.out is not None:
            atomic_write_json(self.out / "summary.json", summary)
        return summary
