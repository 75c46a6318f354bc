"""ISAC and MASAC: soft actor-critic over the rollers of every line, one actor on local observations.

Each line step stores one transition per line (every roller's local observation, the line's
state, the rollers' actions and rewards); a gradient step samples ``batch_size / N`` of them, so
``batch_size`` roller transitions. Each roller's twin critics are ``Q(o_i, a_i)`` (``critic=local``:
ISAC) or, for ``critic=central`` (MASAC), one network of the line's state and every roller's action
with one output per roller, ``Q_i(s, a_1..a_N)``; the actor's loss is the rollers' mean of
``alpha log pi(a_i) - Q_i(s, a^pi)`` with every roller's action from the current policy (the
centralised policy gradient of FACMAC, Peng et al. 2021), so each roller's action is credited through
its effect on the whole line. Target ``y_i = r_i + gamma (1 - terminated) (min_c Q'_c - alpha log pi(a'_i))``
(a time-out bootstraps), automatic temperature towards ``target_entropy`` per roller, Polyak
targets. The warm-up explores with Gaussian residuals (std ``warmup_std``) around the feed-forward.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Sequence

import torch

from r2r_toolkit.training.marl.nets import GroupMLP, SquashedActor


class Replay:
    """A ring buffer of line transitions (tensors; capacity in line steps)."""

    def __init__(self, capacity: int, n: int) -> None:
        self.capacity, self.n, self.size, self.pos = int(capacity), int(n), 0, 0
        self.data: dict[str, torch.Tensor] = {}

    def add(self, **batch: torch.Tensor) -> None:
        B = batch["act"].shape[0]
        if not self.data:
            self.data = {k: torch.zeros((self.capacity, *v.shape[1:]), dtype=v.dtype) for k, v in batch.items()}
        idx = (self.pos + torch.arange(B)) % self.capacity
        for k, v in batch.items():
            self.data[k][idx] = v
        self.pos = int((self.pos + B) % self.capacity)
        self.size = min(self.size + B, self.capacity)

    def sample(self, rows: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        idx = torch.randint(0, self.size, (rows,), generator=generator)
        return {k: v[idx] for k, v in self.data.items()}

    def state_dict(self) -> dict:
        return {"size": self.size, "pos": self.pos, "data": {k: v[:self.size].clone() for k, v in self.data.items()}}

    def load_state_dict(self, d: dict) -> None:
        self.size, self.pos = int(d["size"]), int(d["pos"])
        self.data = {}
        for k, v in d["data"].items():
            full = torch.zeros((self.capacity, *v.shape[1:]), dtype=v.dtype)
            full[:self.size] = v
            self.data[k] = full


class OffPolicySchedule:
    """The off-policy schedule: one step of every line batch (``_explore``), then the gradient steps
    (``_update``) it is owed at ``updates_per_step`` per line step once ``learning_starts`` have passed."""

    o: dict
    views: list
    buffers: list
    steps: int
    owed: float

    def steps_per_iteration(self, lines: Sequence[Any]) -> int:
        return sum(ln.num_lines for ln in lines)

    def iteration(self, lines: Sequence[Any]) -> int:
        """One step of every line batch, then the gradient steps it is owed; the line steps taken."""
        for line, view, buf in zip(lines, self.views, self.buffers, strict=True):
            self._explore(line, view, buf)
        done = self.steps_per_iteration(lines)
        self.steps += done
        if self.steps >= int(self.o["learning_starts"]):
            self.owed += float(self.o["updates_per_step"]) * done
            while self.owed >= 1.0:
                self._update()
                self.owed -= 1.0
        return done

    def _explore(self, line: Any, view: Any, buf: Any) -> None:
        raise NotImplementedError

    def _update(self) -> None:
        raise NotImplementedError


class SACUpdate(OffPolicySchedule):
    """The networks, optimisers and replay of the multi-agent SAC, and one env step of it.

    Parameters are those of :class:`~r2r_toolkit.training.marl.ppo.PPOUpdate`.
    """

    squash = "tanh"

    def __init__(self, opts: dict, views: Sequence[Any], groups: int, reward_fn: Any, generator: torch.Generator) -> None:
        self.o, self.views, self.reward_fn, self.gen = opts, list(views), reward_fn, generator
        arch, act = list(opts["net_arch"]), str(opts["activation"])
        self.actor = SquashedActor(12, arch, groups, act, float(opts["init_std"]), float(opts["actor_out_gain"]),
                                   generator, anchored=self.views[0].anchored)
        view = self.views[0]
        if view.central:  # one network per line: (state, every action) -> each roller's Q
            self.critics = torch.nn.ModuleList([GroupMLP([view.critic_dim(True), *arch, view.n], 1, act, 1.0, generator)
                                                for _ in range(2)])
        else:  # each roller's own Q(o_i, a_i), in its parameter group
            self.critics = torch.nn.ModuleList([GroupMLP([view.critic_dim(True), *arch, 1], groups, act, 1.0, generator)
                                                for _ in range(2)])
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(float(opts["init_ent_coef"])), requires_grad=True)
        lr = float(opts["learning_rate"])
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=lr)
        te = opts.get("target_entropy")
        self.target_entropy = -1.0 if te is None else float(te)
        self.buffers = [Replay(int(opts["buffer_size"]), v.n) for v in self.views]
        self.steps, self.owed = 0, 0.0
        self.stats: dict[str, float] = {}

    def policy_mlp(self):
        return self.actor.mlp

    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        return self.actor.deterministic(x)

    @torch.no_grad()
    def _explore(self, line: Any, view: Any, buf: Replay) -> None:
        local, state = line.observe()
        if self.steps < int(self.o["learning_starts"]):
            a = (float(self.o["warmup_std"]) * torch.randn(local.shape[:-1], generator=self.gen)).clamp(-1.0, 1.0)
        else:
            a = self.actor.sample(view.actor(local), self.gen)[0].squeeze(-1)
        step = line.step(a)
        buf.add(local=local, state=state, act=a, rew=self.reward_fn(step.reward), next_local=step.final_local,
                next_state=step.final_state, term=step.terminated.float())

    def _q(self, nets: Any, view: Any, b: dict, local_key: str, state_key: str, act: torch.Tensor) -> list:
        """Each twin's Q of every roller, (rows, N)."""
        x = view.critic(b[local_key], b[state_key], act)
        if view.central:
            return [q(x[:, None]).squeeze(1) for q in nets]
        return [q(x).squeeze(-1) for q in nets]

    def _update(self) -> None:
        gamma, tau = float(self.o["gamma"]), float(self.o["tau"])
        alpha = self.log_alpha.exp().detach()
        closs = torch.zeros(())
        batches = []
        for view, buf in zip(self.views, self.buffers, strict=True):
            b = buf.sample(max(1, int(self.o["batch_size"]) // view.n), self.gen)
            with torch.no_grad():
                a2, logp2 = self.actor.sample(view.actor(b["next_local"]), self.gen)
                q2 = torch.min(*self._q(self.targets, view, b, "next_local", "next_state", a2.squeeze(-1)))
                y = b["rew"] + gamma * (1.0 - b["term"])[:, None] * (q2 - alpha * logp2)
            qs = self._q(self.critics, view, b, "local", "state", b["act"])
            closs = closs + 0.5 * sum((q - y).pow(2).mean() for q in qs)
            a_pi, logp = self.actor.sample(view.actor(b["local"]), self.gen)
            batches.append((view, b, a_pi.squeeze(-1), logp))
        self.critic_opt.zero_grad(set_to_none=True)
        closs.backward()
        self.critic_opt.step()
        # the actor through the updated critics (SB3's order), with the actions drawn above
        aloss = torch.zeros(())
        for view, b, a_pi, logp in batches:
            qpi = torch.min(*self._q(self.critics, view, b, "local", "state", a_pi))
            aloss = aloss + (alpha * logp - qpi).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        aloss.backward()
        self.actor_opt.step()
        logp_all = torch.cat([lp.reshape(-1) for *_, lp in batches]).detach()
        tloss = -(self.log_alpha * (logp_all + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        tloss.backward()
        self.alpha_opt.step()
        with torch.no_grad():
            for t, c in zip(self.targets.parameters(), self.critics.parameters(), strict=True):
                t.lerp_(c, tau)
        self.stats = {"critic_loss": float(closs.detach()), "actor_loss": float(aloss.detach()), "alpha": float(alpha),
                      "entropy": float(-logp_all.mean())}

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critics": self.critics.state_dict(),
                "targets": self.targets.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "alpha_opt": self.alpha_opt.state_dict(), "buffers": [b.state_dict() for b in self.buffers],
                "steps": self.steps, "owed": self.owed}

    def load_state_dict(self, d: dict) -> None:
        self.actor.load_state_dict(d["actor"])
        self.critics.load_state_dict(d["critics"])
        self.targets.load_state_dict(d["targets"])
        with torch.no_grad():
            self.log_alpha.copy_(d["log_alpha"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.alpha_opt.load_state_dict(d["alpha_opt"])
        for b, s in zip(self.buffers, d["buffers"], strict=True):
            b.load_state_dict(s)
        self.steps, self.owed = int(d["steps"]), float(d["owed"])
