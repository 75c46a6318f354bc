"""The hand-written engine of the fast SAC (``engine="manual"``); a first read can skip it.

:mod:`.sac` states the update through torch autograd. This module runs the same update, step for
step, with the MLP forward and backward passes written out (:mod:`.manual`), the small steps
between them as one C call each where a compiler is found (:mod:`.kernels`), the bf16 hidden
layers on Intel AMX where the CPU has it, and the fused Adam called without its Python
bookkeeping. It is the faster one on CPU, and ``torch.compile`` of the autograd losses does not
close the gap: ``python benchmarks/fast_sac_engines.py`` measures the three (docs/fast_sac.md). Both engines give the
same numbers in fp32 (``tests/test_fast_sac.py``).
"""

from __future__ import annotations

from typing import Optional

import torch

from r2r_toolkit.training.fast_sac import kernels, manual
from r2r_toolkit.training.fast_sac.nets import HeadTape, squashed_gaussian, squashed_gaussian_with_tape


class DirectFusedAdam:
    """``opt.step()`` of a fused CPU Adam without its Python bookkeeping.

    The first step goes through ``opt.step()`` (it creates the state); later steps call
    ``torch._fused_adam_`` on the optimiser's own state tensors, as ``torch.optim.Adam``'s fused
    path does (steps + 1, then the kernel), so ``opt.state_dict()`` stays valid. Call
    :meth:`invalidate` after ``opt.load_state_dict`` (it replaces the state tensors); the next step
    then reads the loaded state and takes the same path as a run that was never interrupted.
    """

    def __init__(self, opt: torch.optim.Adam) -> None:
        self.opt = opt
        self._state: Optional[tuple] = None

    def invalidate(self) -> None:
        self._state = None

    def _read_state(self) -> bool:
        """Point at the optimiser's state tensors; False where it has none yet (before its first step)."""
        params = list(self.opt.param_groups[0]["params"])
        st = [self.opt.state.get(p, {}) for p in params]
        if not all("exp_avg" in s for s in st):
            return False
        self._state = (params, [s["exp_avg"] for s in st], [s["exp_avg_sq"] for s in st], [s["step"] for s in st])
        return True

    def step(self) -> None:
        group = self.opt.param_groups[0]
        if self._state is None and not self._read_state():
            self.opt.step()
            self._read_state()
            return
        params, exp_avgs, exp_avg_sqs, steps = self._state
        torch._foreach_add_(steps, 1)
        beta1, beta2 = group["betas"]
        torch._fused_adam_(params, [p.grad for p in params], exp_avgs, exp_avg_sqs, [], steps,
                           amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                           weight_decay=group["weight_decay"], eps=group["eps"], maximize=False,
                           grad_scale=None, found_inf=None)


class KernelAdam(DirectFusedAdam):
    """:class:`DirectFusedAdam` as one C call (:class:`.kernels.AdamStep`) that also writes the
    manual engine's bf16 weight copies; :meth:`step` returns True when it wrote them."""

    def __init__(self, opt: torch.optim.Adam, weights: manual.MLPWeights, extra: int,
                 polyak: Optional[tuple] = None) -> None:
        super().__init__(opt)
        weights.keep_bf16_weight_grads()  # read directly: no cast of the bf16 weight gradients
        self.weights = weights
        self.copies = [*weights.copies, *([None] * extra)]
        self._kernel: Optional[kernels.AdamStep] = None
        # (target params, their bf16 copies, tau): the Polyak step in the same C pass, after the Adam step
        self.polyak = polyak
        self.polyak_done = False

    def invalidate(self) -> None:
        super().invalidate()
        self._kernel = None

    def _make_kernel(self) -> None:
        params, exp_avgs, exp_avg_sqs, steps = self._state
        targets, target_copies = (self.polyak[0], self.polyak[1]) if self.polyak else (None, None)
        self._kernel = kernels.AdamStep(self.weights.lib, params, exp_avgs, exp_avg_sqs, self.copies,
                                        targets, target_copies)
        self._t = int(steps[0].item())

    def step(self) -> bool:
        if self._state is None and self._read_state():  # a loaded state (resume): on with the C path
            self._make_kernel()
        if self._state is None:  # opt.step() creates the state (the caller refreshes the copies)
            for p, g in zip(self.opt.param_groups[0]["params"], self.weights.adam_grads, strict=False):  # + log alpha
                if g.dtype != torch.float32:
                    p.grad.copy_(g)  # opt.step() reads the fp32 .grad
            super().step()
            self._make_kernel()
            self.polyak_done = False
            return False
        params = self._state[0]
        self._t += 1  # the optimiser's step tensors follow in sync()
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        grads = self.weights.adam_grads
        grads = [*grads, *(p.grad for p in params[len(grads):])]
        self._kernel.step(grads, group["lr"], beta1, beta2, group["eps"], self._t,
                          self.polyak[2] if self.polyak else 0.0)
        self.polyak_done = self.polyak is not None
        return True

    def sync(self) -> None:
        """Write the step count into the optimiser's step tensors (advanced lazily: one Python int
        instead of a tensor op per parameter each step); call before reading ``opt.state``."""
        if self._state is not None:
            for t in self._state[3]:
                t.fill_(self._t)


def stepper(opt: torch.optim.Adam, hp, weights: Optional[manual.MLPWeights] = None, extra: int = 0,
             polyak: Optional[tuple] = None):
    """What the update calls to step ``opt``: for ``optimizer_impl=fused`` the direct fused call,
    or, where the manual engine's C kernels are built (``weights``), the C Adam that also
    writes the bf16 copies (``extra`` parameters after the network's have none, e.g. log alpha)
    and, with ``polyak`` (target params, their bf16 copies, tau), the targets' Polyak step."""
    if hp.optimizer_impl != "fused":
        return opt
    if weights is not None and weights.lib is not None:
        return KernelAdam(opt, weights, extra, polyak)
    return DirectFusedAdam(opt)


def invalidate(step) -> None:
    """After ``opt.load_state_dict``: the next step reads the loaded state."""
    if isinstance(step, DirectFusedAdam):
        step.invalidate()


def sync(step) -> None:
    """Bring an optimiser's step count up to date (the C Adam advances its own)."""
    if isinstance(step, KernelAdam):
        step.sync()


def act(self, obs: torch.Tensor, eps: Optional[torch.Tensor] = None) -> torch.Tensor:
    """:meth:`BatchedSAC.act` of ``sac`` (``self``) on the fp32 master weights."""
    with torch.no_grad():
        if (self.hp.anchor if eps is None else self.train_anchor) is not None:
            B = obs.shape[1]
            out, _ = manual.forward(self._w_act, torch.cat((obs, self.anchor_obs(obs)), dim=1))
            out = self._anchored(out, B)
        else:
            out, _ = manual.forward(self._w_act, obs)
        if eps is not None and self._w_act.lib is not None:
            return kernels.squashed_gaussian(self._w_act.lib, out, eps, self.hp.act_dim, False)[0]
        return squashed_gaussian(out, eps, self.hp.act_dim)[0]


def update(self, *args, **kwargs) -> dict[str, torch.Tensor]:
    """:meth:`BatchedSAC.update` of ``sac`` (``self``) with this engine (no autograd)."""
    with torch.no_grad():
        return _update(self, *args, **kwargs)


def _update(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
        next_obs: torch.Tensor, done: torch.Tensor, eps: torch.Tensor,
        update_actor: bool = True) -> dict[str, torch.Tensor]:
    """:meth:`BatchedSAC.update` of ``sac`` (``self``) with the MLP passes of :mod:`.manual`
    (the same steps in the same order).

    Runs under the caller's ``torch.no_grad()``: no step needs autograd. Where the C kernels
    are built, the small steps between the MLP passes (inputs, head, target, losses and their
    gradients, Polyak) are one C call each (:mod:`.kernels`); otherwise eager ops.
    """
    hp, A = self.hp, self.hp.act_dim
    E, B = obs.shape[0], obs.shape[1]
    w_actor, w_critic, w_target = self._w["actor"], self._w["critic"], self._w["critic_target"]
    lib, dtype = w_actor.lib, w_actor.dtype
    alpha = self.log_alpha.detach().exp()
    # The actor on obs and next_obs in one pass (the same weights); only the obs rows get a gradient.
    anchored = self.train_anchor is not None
    if anchored:  # rows [obs, anchor(obs), next_obs, anchor(next_obs)]; the first 2B carry the gradient
        x = torch.cat((obs, self.anchor_obs(obs), next_obs, self.anchor_obs(next_obs)), dim=1)
        x = x.to(dtype).contiguous() if lib else x
        out_all, actor_tape = manual.forward(w_actor, x, keep=True, tag="actor")
        out_both = torch.cat((self._anchored(out_all, B), self._anchored(out_all[:, 2 * B:], B)), dim=1)
    else:
        x = kernels.actor_input(lib, obs, next_obs, dtype) if lib else torch.cat((obs, next_obs), dim=1)
        out_both, actor_tape = manual.forward(w_actor, x, keep=True, tag="actor")
    if lib:
        act_pi, log_prob, std, in_range, lp_mean = kernels.squashed_gaussian(lib, out_both[:, :B], eps[0], A, True)
        head = HeadTape(act_pi, log_prob, std, eps[0], in_range)
        next_act, next_log_prob = kernels.squashed_gaussian(lib, out_both[:, B:], eps[1], A, False)[:2]
        ent_mean = lp_mean + self.target_entropy  # (E,) mean over the batch of log_prob + target
    else:
        head = squashed_gaussian_with_tape(out_both[:, :B], eps[0], A)
        act_pi, log_prob = head.action, head.log_prob
        next_act, next_log_prob = squashed_gaussian(out_both[:, B:], eps[1], A)
        ent_mean = (log_prob + self.target_entropy).mean(1)
    ent_loss = -self.log_alpha.detach() * ent_mean
    g_log_alpha = -ent_mean  # d ent_loss / d log_alpha (log_prob detached, as SB3)
    next_q, _ = manual.forward(w_target, _critic_input_as(self, lib, next_obs, next_act, dtype), tag="target")
    if lib:
        target = kernels.sac_target(lib, next_q, next_log_prob, alpha, reward, done, hp.gamma)
    else:
        next_q = next_q.view(E, 2, B).amin(1) - alpha[:, None] * next_log_prob
        target = reward + (1.0 - done) * hp.gamma * next_q
    # critic loss 0.5 sum_c mean_b (q - y)^2 and its gradient (q - y) / B
    q, critic_tape = manual.forward(w_critic, _critic_input_as(self, lib, obs, action, dtype), keep=True,
                                    tag="critic")
    if lib:
        critic_loss, g_q = kernels.critic_loss_grad(lib, q, target)
    else:
        diff = q.view(E, 2, B) - target[:, None]
        critic_loss = 0.5 * diff.square().mean(2).sum(1)
        g_q = (diff / B).view(2 * E, B, 1)
    grads, _ = manual.backward(w_critic, critic_tape, g_q, tag="critic")
    self._set_grads(self._critic_params, grads)
    if self._critic_step.step():  # the C Adam writes the bf16 copies itself
        w_critic.pack()
    else:
        w_critic.refresh()

    if not update_actor:  # critic burn-in: the actor and the temperature stay as they are
        _polyak(self, lib, hp, w_target)
        return {"ent_coef": alpha, "ent_coef_loss": ent_loss, "critic_loss": critic_loss,
                "actor_loss": torch.full_like(critic_loss, float("nan"))}

    # Actor loss mean_b(alpha log_prob - min_c Q_c(s, a_pi)) through the updated critics.
    q_pi, pi_tape = manual.forward(w_critic, _critic_input_as(self, lib, obs, act_pi, dtype), keep=True,
                                   tag="q_pi")
    if lib:
        actor_loss, g_q = kernels.actor_loss_grad(lib, q_pi, log_prob, alpha)
    else:
        q_pi = q_pi.view(E, 2, B)
        q_min = q_pi.amin(1)
        actor_loss = (alpha[:, None] * log_prob - q_min).mean(1)
        ties = (q_pi == q_min[:, None]).float()  # amin's gradient is shared among equal values
        g_q = (-ties / (ties.sum(1, keepdim=True) * B)).view(2 * E, B, 1)
    _, g_x = manual.backward(w_critic, pi_tape, g_q, weight_grads=False, input_grad=True, tag="q_pi")
    if lib:
        g_out = kernels.squashed_gaussian_backward(lib, head.action, head.std, head.eps, head.in_range, g_x,
                                                   (alpha / B).contiguous())
    else:
        g_act = g_x.float().view(E, 2, B, -1)[..., -A:].sum(1)
        g_out = manual.squashed_gaussian_backward(head, g_act, (alpha / B)[:, None, None])
    if anchored:  # d mean(anchor) = -d mean; the anchor's log-std is not used
        g_anchor = -g_out.float()
        g_anchor[..., A:] = 0.0
        g_out = torch.cat((g_out.float(), g_anchor), dim=1).to(g_out.dtype)
        grads, _ = manual.backward(w_actor, actor_tape, g_out, rows=2 * B, tag="actor")
    else:
        grads, _ = manual.backward(w_actor, actor_tape, g_out, rows=B, tag="actor")
    self._set_grads(self._actor_params, grads)
    if self.log_alpha.grad is None:
        self.log_alpha.grad = torch.zeros_like(self.log_alpha)
    self.log_alpha.grad.copy_(g_log_alpha)  # one buffer: the C Adam's pointers to it stay valid
    if self._actor_step.step():
        w_actor.pack()
    else:
        w_actor.refresh()

    _polyak(self, lib, hp, w_target)
    return {"ent_coef": alpha, "ent_coef_loss": ent_loss, "critic_loss": critic_loss, "actor_loss": actor_loss}

def _polyak(self, lib, hp, w_target: manual.MLPWeights) -> None:
    """The targets' Polyak step of the manual engine (already done where the C Adam did it)."""
    if getattr(self._critic_step, "polyak_done", False):  # done in the critics' C Adam pass
        w_target.pack()
    elif lib:
        kernels.polyak_(lib, self.critic_target.flat, self.critic.flat, hp.tau, w_target.flat_copy)
        w_target.pack()
    else:
        torch._foreach_mul_(self._target_params, 1.0 - hp.tau)
        torch._foreach_add_(self._target_params, self._critic_params, alpha=hp.tau)
        w_target.refresh()

def _critic_input_as(self, lib, obs: torch.Tensor, act: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """:meth:`_critic_input` in the compute dtype (one C pass where the kernels are built)."""
    if lib:
        return kernels.critic_input(lib, obs, act, dtype)
    return self._critic_input(obs, act).to(dtype)
