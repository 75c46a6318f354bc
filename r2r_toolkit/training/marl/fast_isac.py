"""ISAC on the project's batched SAC engine (:class:`~r2r_toolkit.training.fast_sac.sac.BatchedSAC`).

With local critics, independent SAC over the rollers is single-agent SAC on the rollers'
transitions ``(o_i, a_i, r_i, o'_i)``: one "run" of the batched engine per parameter group (one
for a shared policy, whose batches mix every roller's transitions; N for per-agent networks,
run i learning from roller i's). So ``algo=isac`` uses the engine's hand-written update (its C
kernels where a compiler is found), its anchored actor and its Adam, about 2-3x faster on CPU
than the autograd update of :mod:`.sac` (which ``algo=masac``, a centralised critic, needs).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import torch

from r2r_toolkit.controllers.marl import ANCHOR_COPY, ANCHOR_ZERO
from r2r_toolkit.training.marl.sac import OffPolicySchedule


class GroupReplay:
    """Per-group ring buffers of roller transitions, (G, capacity, ·), filled many rows at a time."""

    FIELDS = ("obs", "action", "reward", "next_obs", "done")

    def __init__(self, groups: int, capacity: int, obs_dim: int) -> None:
        G, C = int(groups), int(capacity)
        self.G, self.capacity, self.pos, self.size = G, C, 0, 0
        self.obs, self.next_obs = torch.zeros(G, C, obs_dim), torch.zeros(G, C, obs_dim)
        self.action, self.reward, self.done = torch.zeros(G, C, 1), torch.zeros(G, C), torch.zeros(G, C)

    def add(self, obs, action, reward, next_obs, done) -> None:
        """Rows (G, R, ·) for every group."""
        R = obs.shape[1]
        idx = (self.pos + torch.arange(R)) % self.capacity
        for name, val in zip(self.FIELDS, (obs, action, reward, next_obs, done), strict=True):
            getattr(self, name)[:, idx] = val
        self.pos = int((self.pos + R) % self.capacity)
        self.size = min(self.size + R, self.capacity)

    def sample(self, rows: int, generator: torch.Generator) -> list[torch.Tensor]:
        idx = torch.randint(0, self.size, (self.G, rows), generator=generator)
        g = torch.arange(self.G)[:, None]
        return [getattr(self, name)[g, idx] for name in self.FIELDS]

    def state_dict(self) -> dict:
        return {"pos": self.pos, "size": self.size, **{k: getattr(self, k)[:, :self.size].clone() for k in self.FIELDS}}

    def load_state_dict(self, d: dict) -> None:
        n = int(d["size"])
        for k in self.FIELDS:
            getattr(self, k)[:, :n] = d[k]
        self.pos, self.size = int(d["pos"]), n


class FastISACUpdate(OffPolicySchedule):
    """ISAC through the batched SAC engine; the interface of :class:`~.sac.SACUpdate`.

    Parameters are those of :class:`~r2r_toolkit.training.marl.ppo.PPOUpdate`; ``views`` must
    have local critics.
    """

    squash = "tanh"

    def __init__(self, opts: dict, views: Sequence[Any], groups: int, reward_fn: Any, generator: torch.Generator) -> None:
        from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper

        self.o, self.views, self.reward_fn, self.gen, self.G = opts, list(views), reward_fn, generator, int(groups)
        anchor = None
        if self.views[0].anchored:
            anchor = (tuple(s for s, _ in ANCHOR_COPY), tuple(d for _, d in ANCHOR_COPY), tuple(ANCHOR_ZERO))
        te = opts.get("target_entropy")
        self.hp = SACHyper(obs_dim=12, act_dim=1, net_arch=tuple(int(w) for w in opts["net_arch"]),
                           activation=str(opts["activation"]), learning_rate=float(opts["learning_rate"]),
                           gamma=float(opts["gamma"]), tau=float(opts["tau"]),
                           target_entropy=None if te is None else float(te),
                           init_log_alpha=math.log(float(opts["init_ent_coef"])),
                           init_log_std=math.log(float(opts["init_std"])),
                           actor_out_gain=float(opts["actor_out_gain"]), bf16=False, anchor=anchor)
        gens = [torch.Generator().manual_seed(int(torch.randint(0, 2**31 - 1, (1,), generator=generator)))
                for _ in range(self.G)]
        self.sac = BatchedSAC(self.G, self.hp, gens)
        self.buffers = [GroupReplay(self.G, int(opts["buffer_size"]) * (v.n // self.G), 12) for v in self.views]
        self.steps, self.owed = 0, 0.0
        self.stats: dict[str, float] = {}
        self.rows = max(1, int(opts["batch_size"]) // (self.G * len(self.buffers)))

    # the layout of the roller axis onto the engine's (group, batch) axes
    def _to_groups(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, ·) -> (G, B N / G, ·): shared, every roller in one batch; per-agent, roller i to run i."""
        if self.G == 1:
            return x.reshape(1, -1, *x.shape[2:])
        return x.transpose(0, 1)

    def _from_groups(self, x: torch.Tensor, B: int) -> torch.Tensor:
        if self.G == 1:
            return x.reshape(B, -1, *x.shape[2:])
        return x.transpose(0, 1)

    def policy_layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """The actor as (W (G, in, out), b (G, out)) per layer (the mean and log-std heads both)."""
        per = [self.sac.run_actor(e) for e in range(self.G)]
        return [(torch.stack([p[i][0] for p in per]), torch.stack([p[i][1] for p in per])) for i in range(len(per[0]))]

    def policy_mlp(self):
        """The actor's layers in :class:`~.nets.GroupMLP`'s layout, for :func:`~.policy.save_policy`."""
        from types import SimpleNamespace

        layers = self.policy_layers()
        return SimpleNamespace(weights=[w for w, _ in layers], biases=[b for _, b in layers],
                               activation=self.hp.activation, groups=self.G)

    def deterministic(self, x: torch.Tensor) -> torch.Tensor:
        """(..., N, 1) deterministic actions of transformed local observations (..., N, 12)."""
        B = x.shape[0]
        return self._from_groups(self.sac.act(self._to_groups(x[..., :12].contiguous())), B)

    @torch.no_grad()
    def _explore(self, line: Any, view: Any, buf: GroupReplay) -> None:
        local, _ = line.observe()
        x = view.local_tf(local)
        B = x.shape[0]
        if self.steps < int(self.o["learning_starts"]):
            a = (float(self.o["warmup_std"]) * torch.randn(local.shape[:-1], generator=self.gen)).clamp(-1.0, 1.0)
        else:
            xg = self._to_groups(x)
            eps = torch.randn((*xg.shape[:-1], 1), generator=self.gen)
            a = self._from_groups(self.sac.act(xg, eps), B).squeeze(-1)
        step = line.step(a)
        r = self.reward_fn(step.reward)
        done = step.terminated.float()[:, None].expand_as(r)
        buf.add(self._to_groups(x), self._to_groups(a[..., None]), self._to_groups(r),
                self._to_groups(view.local_tf(step.final_local)), self._to_groups(done))

    def _update(self) -> None:
        obs, act, rew, nxt, done = [], [], [], [], []
        for buf in self.buffers:
            o, a, r, n, d = buf.sample(self.rows, self.gen)
            obs.append(o), act.append(a), rew.append(r), nxt.append(n), done.append(d)
        cat = lambda xs: torch.cat(xs, 1)  # noqa: E731  (a mix of lines: one batch)
        obs, act, rew, nxt, done = map(cat, (obs, act, rew, nxt, done))
        eps = torch.randn((2, *act.shape), generator=self.gen)
        out = self.sac.update(obs, act, rew, nxt, done, eps)
        self.stats = {k: float(v.float().mean()) for k, v in out.items()}

    def state_dict(self) -> dict:
        return {"sac": self.sac.state_dict(), "buffers": [b.state_dict() for b in self.buffers],
                "steps": self.steps, "owed": self.owed}

    def load_state_dict(self, d: dict) -> None:
        self.sac.load_state_dict(d["sac"])
        for b, s in zip(self.buffers, d["buffers"], strict=True):
            b.load_state_dict(s)
        self.steps, self.owed = int(d["steps"]), float(d["owed"])
