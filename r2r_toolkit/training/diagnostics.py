"""Instruments of a SAC run, recorded at every evaluation into ``diagnostics.csv``.

What they show (see ``docs/sac_diagnosis.md`` for how they are read):

========================  ==================================================================
column                    meaning
========================  ==================================================================
``ent_coef``              temperature alpha
``entropy``               -mean log pi(a|s) over a replay batch [nats]
``policy_std``            mean pre-tanh std of the policy over the batch (normalised action)
``critic_loss``           0.5 sum_c mean (Q_c - y)^2 on the batch (the update's loss)
``actor_loss``            mean (alpha log pi - min_c Q_c) on the batch
``critic_grad_norm``      L2 norm of the critic loss gradient over both critics' parameters
``actor_grad_norm``       L2 norm of the actor loss gradient over the actor's parameters
``q_mean``                mean min_c Q_c(s, a) over the evaluation episodes' states
``mc_return``             mean discounted return actually collected from the same states
``q_bias``                ``q_mean - mc_return`` (> 0: over-estimation)
``ep_<term>``             each term of Eq. 4 (signed, scaled as in the reward) summed over an
                          episode, mean over the last training episodes: tension, velocity,
                          effort, smoothness, violation, success; ``ep_reward`` is their sum
``episodes``              training episodes finished since the previous evaluation
``hard_limit_fraction``   of those, the fraction that ended at a hard physical limit
========================  ==================================================================

Q and the returns are in the task's reward units (the learner's ``reward_scale`` divided
out); the losses and gradient norms are the learner's own (with its reward scale). Q is the
*soft* value (its target includes the entropy bonus) of the stochastic policy, the return is
that of the deterministic evaluation policy: with a small temperature the two agree, and a gap
much larger than the returns themselves is the critic's error. Only states at least ``MC_TAIL``
steps before the episode's end are compared, so the truncated tail weighs at most
``gamma^MC_TAIL`` (0.05 at gamma = 0.99).
"""

from __future__ import annotations

import csv
import io
from collections import deque
from pathlib import Path
from typing import Optional

import numpy as np

from r2r_toolkit.task.reward import REWARD_TERM_NAMES, RewardTerms, reward_contributions
from r2r_toolkit.task.spec import RewardSpec
from r2r_toolkit.training.checkpoint import atomic_write_text

DIAG_COLUMNS = ("timesteps", "ent_coef", "entropy", "policy_std", "critic_loss", "actor_loss",
                "critic_grad_norm", "actor_grad_norm", "q_mean", "mc_return", "q_bias",
                *(f"ep_{t}" for t in REWARD_TERM_NAMES), "ep_reward", "episodes", "hard_limit_fraction")
MC_TAIL = 300


class EpisodeTerms:
    """Per-run sums of the reward terms over training episodes.

    Parameters
    ----------
    spec : RewardSpec
    n_runs : int
    keep : int
        Finished episodes over which :meth:`summary` averages the term sums.
    """

    def __init__(self, spec: RewardSpec, n_runs: int, keep: int = 10) -> None:
        self.spec, self.E = spec, int(n_runs)
        self.current = np.zeros((self.E, len(REWARD_TERM_NAMES)))
        self.done: list[deque] = [deque(maxlen=keep) for _ in range(self.E)]
        self.ended = np.zeros(self.E, dtype=np.int64)
        self.at_limit = np.zeros(self.E, dtype=np.int64)

    def add(self, run: int, terms: RewardTerms, terminated: bool, finished: bool) -> None:
        """Add one step of run ``run`` (terms of a batch of one line)."""
        w = reward_contributions(self.spec, terms)[0]
        self.current[run] += np.where(np.isfinite(w), w, 0.0)
        if finished:
            self.done[run].append(self.current[run].copy())
            self.current[run] = 0.0
            self.ended[run] += 1
            self.at_limit[run] += int(terminated)

    def summary(self, run: int) -> dict[str, float]:
        """Mean term sums of the last episodes and the hard-limit fraction since the last call."""
        out: dict[str, float] = {}
        if self.done[run]:
            m = np.mean(np.stack(self.done[run]), axis=0)
            out.update({f"ep_{t}": float(v) for t, v in zip(REWARD_TERM_NAMES, m, strict=True)})
            out["ep_reward"] = float(m.sum())
        else:
            out.update({f"ep_{t}": float("nan") for t in REWARD_TERM_NAMES})
            out["ep_reward"] = float("nan")
        n = int(self.ended[run])
        out["episodes"] = n
        out["hard_limit_fraction"] = float(self.at_limit[run] / n) if n else float("nan")
        self.ended[run], self.at_limit[run] = 0, 0
        return out

    def state(self) -> dict:
        return {"current": self.current.copy(), "done": [list(d) for d in self.done],
                "ended": self.ended.copy(), "at_limit": self.at_limit.copy()}

    def load_state(self, d: dict) -> None:
        self.current = np.asarray(d["current"], dtype=np.float64).copy()
        for q, items in zip(self.done, d["done"], strict=True):
            q.clear()
            q.extend(np.asarray(x) for x in items)
        self.ended, self.at_limit = np.asarray(d["ended"]).copy(), np.asarray(d["at_limit"]).copy()


def discounted_returns(rewards: np.ndarray, alive: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted returns G_t = sum_k gamma^k r_{t+k} within each episode.

    Parameters
    ----------
    rewards, alive : array (K, ...)
        Per-step rewards and whether the episode was still running at that step (a finished
        episode's later steps count zero).
    """
    G = np.zeros_like(rewards, dtype=np.float64)
    acc = np.zeros(rewards.shape[1:])
    for k in range(rewards.shape[0] - 1, -1, -1):
        acc = np.where(alive[k], rewards[k] + gamma * acc, 0.0)
        G[k] = acc
    return G


def q_against_return(q: np.ndarray, G: np.ndarray, alive: np.ndarray) -> dict[str, float]:
    """Mean Q and mean return over the states where ``alive`` (arrays of one shape; the caller
    passes the first ``max_steps - MC_TAIL`` steps)."""
    if not alive.any():
        return {"q_mean": float("nan"), "mc_return": float("nan"), "q_bias": float("nan")}
    qm, gm = float(q[alive].mean()), float(G[alive].mean())
    return {"q_mean": qm, "mc_return": gm, "q_bias": qm - gm}


def sac_batch_stats(sac, obs, action, reward, next_obs, done, eps) -> list[dict[str, float]]:
    """Losses, gradient norms, temperature, entropy and std of a :class:`BatchedSAC` on a batch.

    The update's own losses (:meth:`BatchedSAC.critic_loss`, :meth:`BatchedSAC.actor_loss`, on
    the fp32 masters through autograd), without stepping any optimiser. Shapes as :meth:`BatchedSAC.update`; returns one dict per run.
    """
    import torch

    from r2r_toolkit.training.fast_sac.nets import LOG_STD_MAX, LOG_STD_MIN

    A, E = sac.hp.act_dim, sac.E
    alpha = sac.log_alpha.detach().exp()
    critic_loss, out, act_pi, log_prob = sac.critic_loss(obs, action, reward, next_obs, done, eps)
    g_c = torch.autograd.grad(critic_loss.sum(), sac.critic.parameters())
    actor_loss = sac.actor_loss(obs, act_pi, log_prob)
    g_a = torch.autograd.grad(actor_loss.sum(), sac.actor.parameters())
    critic_loss, actor_loss = critic_loss.detach(), actor_loss.detach()
    c_norm = torch.stack([g.reshape(E, -1).square().sum(1) for g in g_c]).sum(0).sqrt()
    a_norm = torch.stack([g.reshape(E, -1).square().sum(1) for g in g_a]).sum(0).sqrt()
    std = out.detach()[..., A:].clamp(LOG_STD_MIN, LOG_STD_MAX).exp().mean((1, 2))
    ent = -log_prob.detach().mean(1)
    return [{"ent_coef": float(alpha[e]), "entropy": float(ent[e]), "policy_std": float(std[e]),
             "critic_loss": float(critic_loss[e]), "actor_loss": float(actor_loss[e]),
             "critic_grad_norm": float(c_norm[e]), "actor_grad_norm": float(a_norm[e])} for e in range(E)]


def write_diagnostics(path: Path, rows: list[dict]) -> None:
    """Atomically write the diagnostics rows as CSV (pandas reads it)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(DIAG_COLUMNS), lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, float("nan")) for k in DIAG_COLUMNS})
    atomic_write_text(path, buf.getvalue())


class ScalarLog:
    """TensorBoard scalars of a run folder (``tb/``), where tensorboard is installed."""

    def __init__(self, folder: Optional[Path]) -> None:
        self.writer = None
        if folder is None:
            return
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # tensorboard is a dependency; a stripped install still trains
            return
        self.writer = SummaryWriter(str(folder))

    def add(self, row: dict, step: int, prefix: str = "diag/") -> None:
        if self.writer is None:
            return
        for k, v in row.items():
            if k != "timesteps" and isinstance(v, (int, float)) and np.isfinite(v):
                self.writer.add_scalar(prefix + k, float(v), step)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def sb3_batch_stats(model) -> dict[str, float]:
    """:func:`sac_batch_stats` for a Stable-Baselines3 SAC model (one replay batch)."""
    import torch
    from torch.nn import functional as F

    rb = model.replay_buffer
    data = rb.sample(model.batch_size, env=model._vec_normalize_env)
    if model.ent_coef_optimizer is not None:
        ent_coef = torch.exp(model.log_ent_coef.detach())
    else:
        ent_coef = model.ent_coef_tensor
    with torch.no_grad():
        next_act, next_lp = model.actor.action_log_prob(data.next_observations)
        next_q = torch.cat(model.critic_target(data.next_observations, next_act), dim=1)
        next_q, _ = torch.min(next_q, dim=1, keepdim=True)
        next_q = next_q - ent_coef * next_lp.reshape(-1, 1)
        target = data.rewards + (1 - data.dones) * model.gamma * next_q
    qs = model.critic(data.observations, data.actions)
    critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in qs)
    c_params = [p for p in model.critic.parameters() if p.requires_grad]
    g_c = torch.autograd.grad(critic_loss, c_params, allow_unused=True)
    act_pi, log_prob = model.actor.action_log_prob(data.observations)
    q_pi, _ = torch.min(torch.cat(model.critic(data.observations, act_pi), dim=1), dim=1, keepdim=True)
    actor_loss = (ent_coef * log_prob.reshape(-1, 1) - q_pi).mean()
    a_params = [p for p in model.actor.parameters() if p.requires_grad]
    g_a = torch.autograd.grad(actor_loss, a_params, allow_unused=True)
    with torch.no_grad():
        _, log_std, _ = model.actor.get_action_dist_params(data.observations)
    norm = lambda gs: float(torch.sqrt(sum(g.square().sum() for g in gs if g is not None)))  # noqa: E731
    return {"ent_coef": float(ent_coef), "entropy": float(-log_prob.detach().mean()),
            "policy_std": float(log_std.exp().mean()), "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()), "critic_grad_norm": norm(g_c), "actor_grad_norm": norm(g_a)}


def sb3_q_check(model, env, seed: int, n_episodes: int, max_steps: int) -> dict[str, float]:
    """Mean Q(s, a) of ``model`` against the discounted return along ``n_episodes`` deterministic
    episodes of the VecEnv ``env`` (one env), re-seeded with ``seed`` first."""
    import torch

    env.seed(seed)
    n_q = max(max_steps - MC_TAIL, 1)
    rews, alive = np.zeros((max_steps, n_episodes)), np.zeros((max_steps, n_episodes), bool)
    obs_q, act_q = [], []
    for ep in range(n_episodes):
        obs = env.reset()
        for k in range(max_steps):
            act, _ = model.predict(obs, deterministic=True)
            if k < n_q:
                obs_q.append(obs[0].copy())
                act_q.append(np.asarray(act[0], dtype=np.float32).copy())
            obs, r, done, _ = env.step(act)
            rews[k, ep], alive[k, ep] = float(r[0]), True
            if done[0]:
                if k < n_q:  # pad the rest of the compared window of this episode
                    obs_q.extend([obs_q[-1]] * (n_q - 1 - k))
                    act_q.extend([act_q[-1]] * (n_q - 1 - k))
                break
    G = discounted_returns(rews, alive, model.gamma)
    with torch.no_grad():
        o = torch.as_tensor(np.stack(obs_q), dtype=torch.float32, device=model.device)
        a = torch.as_tensor(np.stack(act_q), dtype=torch.float32, device=model.device)
        q = torch.min(torch.cat(model.critic(o, a), dim=1), dim=1)[0]
    q = q.cpu().numpy().reshape(n_episodes, n_q).T
    return q_against_return(q, G[:n_q], alive[:n_q])


def make_sb3_diagnostics_callback(run_dir: Path, spec: RewardSpec, eval_env, eval_freq: int, n_episodes: int,
                                  eval_seed: int, max_steps: int, rows: list):
    """An SB3 callback that appends a diagnostics row to ``rows`` every ``eval_freq`` steps
    (and at the end), writes ``diagnostics.csv`` and logs the row to TensorBoard."""
    from stable_baselines3.common.callbacks import BaseCallback

    class DiagnosticsCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.terms = EpisodeTerms(spec, 1)
            self.last = rows[-1]["timesteps"] if rows else 0

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if "reward_terms" in info:
                    self.terms.add(0, RewardTerms(**info["reward_terms"]), "termination" in info, bool(done))
            if self.num_timesteps - self.last >= eval_freq:
                self.record()
            return True

        def _on_training_end(self) -> None:
            if self.num_timesteps > self.last:
                self.record()

        def record(self) -> None:
            row = {"timesteps": int(self.num_timesteps)}
            if self.model.replay_buffer.size() > 0 and self.num_timesteps > self.model.learning_starts:
                row.update(sb3_batch_stats(self.model))
            row.update(sb3_q_check(self.model, eval_env, eval_seed + 1, n_episodes, max_steps))
            row.update(self.terms.summary(0))
            rows.append(row)
            write_diagnostics(Path(run_dir) / "diagnostics.csv", rows)
            for k, v in row.items():
                if k != "timesteps" and isinstance(v, (int, float)) and np.isfinite(v):
                    self.logger.record(f"diag/{k}", float(v))
            self.last = self.num_timesteps

    return DiagnosticsCallback()
