"""MAPPO and IPPO: PPO over the rollers of every line, one actor on local observations.

One iteration collects ``num_steps`` steps of every line (exploring with the Gaussian actor),
computes each roller's GAE advantages with its own critic value (``critic=central``: MAPPO, the
value of the whole line's state seen from that roller; ``critic=local``: IPPO), and takes
``epochs`` passes of ``minibatches`` clipped-surrogate steps. A time-out is bootstrapped with the
value of the observation it ended on. The critic regresses on the learner's reward
(``symlog(reward_scale * r)`` by default); the env's reward and the metrics stay the task's.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from r2r_toolkit.training.marl.nets import GaussianActor, GroupMLP


class PPOUpdate:
    """The networks, the optimiser and one PPO iteration over a list of line batches.

    Parameters
    ----------
    opts : dict
        The ``algo`` options (:class:`~r2r_toolkit.config.algos.MARLOptions`).
    views : list of Views
        One per line batch (a mix of line lengths has one per length).
    groups : int
        Parameter groups (1 shared, N per roller).
    reward_fn : callable
        The learner's reward of the env's (B, N) reward.
    generator : torch.Generator
        Initial weights, sampling and mini-batch order.
    """

    squash = "clip"

    def __init__(self, opts: dict, views: Sequence[Any], groups: int, reward_fn: Any, generator: torch.Generator) -> None:
        self.o, self.views, self.reward_fn, self.gen = opts, list(views), reward_fn, generator
        arch, act = list(opts["net_arch"]), str(opts["activation"])
        self.actor = GaussianActor(12, arch, groups, act, float(opts["init_std"]), float(opts["actor_out_gain"]),
                                   bool(opts["learn_std"]), generator, anchored=self.views[0].anchored)
        self.critic = GroupMLP([self.views[0].critic_dim(False), *arch, 1], groups, act, 1.0, generator)
        params = [p for p in self.actor.parameters() if p.requires_grad] + list(self.critic.parameters())
        self.params = params
        self.opt = torch.optim.Adam(params, lr=float(opts["learning_rate"]))
        self.stats: dict[str, float] = {}

    def policy_mlp(self):
        return self.actor.mlp

    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        return self.actor.deterministic(x)

    def steps_per_iteration(self, lines: Sequence[Any]) -> int:
        return int(self.o["num_steps"]) * sum(ln.num_lines for ln in lines)

    def value(self, view: Any, local: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        return self.critic(view.critic(local, state)).squeeze(-1)

    @torch.no_grad()
    def _collect(self, line: Any, view: Any) -> dict:
        T, gamma = int(self.o["num_steps"]), float(self.o["gamma"])
        buf: dict[str, list] = {k: [] for k in ("x", "c", "a", "logp", "v", "r", "done")}
        for _ in range(T):
            local, state = line.observe()
            x, c = view.actor(local), view.critic(local, state)
            dist = self.actor.dist(x)
            raw = dist.mean + dist.stddev * torch.randn(dist.mean.shape, generator=self.gen)
            step = line.step(raw.squeeze(-1).clamp(-1.0, 1.0))
            r = self.reward_fn(step.reward)
            timeout = step.truncated & ~step.terminated
            if bool(timeout.any()):
                v_end = self.value(view, step.final_local, step.final_state)
                r = r + gamma * v_end * timeout[:, None].float()
            for k, val in (("x", x), ("c", c), ("a", raw), ("logp", dist.log_prob(raw).squeeze(-1)),
                           ("v", self.critic(c).squeeze(-1)), ("r", r),
                           ("done", (step.terminated | step.truncated).float())):
                buf[k].append(val)
        local, state = line.observe()
        last = self.value(view, local, state)
        out = {k: torch.stack(v) for k, v in buf.items()}
        adv = torch.zeros_like(out["r"])
        gae = torch.zeros_like(last)
        lam = float(self.o["gae_lambda"])
        for t in reversed(range(T)):
            nxt = last if t == T - 1 else out["v"][t + 1]
            nonterm = 1.0 - out["done"][t][:, None]
            delta = out["r"][t] + gamma * nxt * nonterm - out["v"][t]
            gae = delta + gamma * lam * nonterm * gae
            adv[t] = gae
        out["ret"] = adv + out["v"]
        out["adv"] = adv
        # samples: line steps (T * B rows), the roller axis kept for the per-roller groups
        return {k: v.reshape(T * v.shape[1], *v.shape[2:]) for k, v in out.items() if k != "done"}

    def iteration(self, lines: Sequence[Any]) -> int:
        """Collect and update once; the line steps taken."""
        data = [self._collect(ln, vw) for ln, vw in zip(lines, self.views, strict=True)]
        allv = torch.cat([d["adv"].reshape(-1) for d in data])
        mean, std = allv.mean(), allv.std() + 1e-8
        for d in data:
            d["adv"] = (d["adv"] - mean) / std
        clip, M = float(self.o["clip"]), int(self.o["minibatches"])
        sums = {"policy_loss": 0.0, "value_loss": 0.0, "approx_kl": 0.0}
        count = 0
        for _ in range(int(self.o["epochs"])):
            perms = [torch.randperm(d["x"].shape[0], generator=self.gen) for d in data]
            for m in range(M):
                loss = torch.zeros(())
                for d, perm in zip(data, perms, strict=True):
                    idx = perm[m * len(perm) // M:(m + 1) * len(perm) // M]
                    dist = self.actor.dist(d["x"][idx])
                    logp = dist.log_prob(d["a"][idx]).squeeze(-1)
                    ratio = (logp - d["logp"][idx]).exp()
                    adv = d["adv"][idx]
                    pl = -torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()
                    vl = (self.critic(d["c"][idx]).squeeze(-1) - d["ret"][idx]).pow(2).mean()
                    ent = dist.entropy().mean()
                    loss = loss + pl + float(self.o["value_coef"]) * vl - float(self.o["entropy_coef"]) * ent
                    sums["policy_loss"] += float(pl.detach())
                    sums["value_loss"] += float(vl.detach())
                    sums["approx_kl"] += float((d["logp"][idx] - logp).mean().detach())
                    count += 1
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.params, float(self.o["max_grad_norm"]))
                self.opt.step()
        self.stats = {k: v / max(count, 1) for k, v in sums.items()}
        self.stats["action_std"] = float(self.actor.log_std.detach().exp().mean())
        return self.steps_per_iteration(lines)

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, d: dict) -> None:
        self.actor.load_state_dict(d["actor"])
        self.critic.load_state_dict(d["critic"])
        self.opt.load_state_dict(d["opt"])
