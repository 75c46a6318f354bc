"""The paper's SAC update (SB3's ``SAC.train`` step for step) over E runs at once.

One :meth:`BatchedSAC.update` is, for every run e independently:

1. actions and log-probs of the current actor on the batch's observations (reparameterised
   with noise ``eps[0]``); temperature loss ``-(log_alpha (log_prob - N).detach()).mean()``
   and one Adam step of ``log_alpha`` (alpha used below is the value *before* this step);
2. target ``y = r + (1 - done) gamma (min_c Q'_c(s', a') - alpha log pi(a'|s'))`` with
   ``a'`` from the current actor (noise ``eps[1]``), ``done`` true only on termination
   (a time-out bootstraps);
3. critic loss ``0.5 sum_c mean (Q_c(s, a) - y)^2``, one Adam step of both critics;
4. actor loss ``mean(alpha log_prob - min_c Q_c(s, a_pi))`` through the *updated* critics
   and the actions of step 1, one Adam step of the actor;
5. Polyak update of the target critics, ``Q' <- (1 - tau) Q' + tau Q`` (with the C kernels done
   inside the critics' Adam pass of step 3: the critics do not change after it and the targets
   are not read again in this update, so the numbers are the same).

Runs share nothing but tensors: each run's losses are means over its own batch and the
total loss is their sum, so every run's gradients equal those of a run alone.

This module is the update through torch autograd (``engine="autograd"``), readable top to
bottom: hyper-parameters, networks and optimisers, the losses, the update, the state. The
hand-written engine (``engine="manual"``, the default: the MLP backward passes written out, C
kernels for the small steps, AMX for the bf16 hidden layers, faster on CPU) lives in
:mod:`.engine`, :mod:`.manual` and :mod:`.kernels`; a first read can skip them. Both engines give
the same numbers in fp32 (``tests/test_fast_sac.py``).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import torch

from r2r_toolkit.config.algos import FastSACOptions
from r2r_toolkit.training.fast_sac import engine, manual
from r2r_toolkit.training.fast_sac.nets import BatchedMLP, squashed_gaussian

ENGINES = ("manual", "autograd")
_OPTIONS = FastSACOptions()  # the values of the options below are stated there once (algo=fast_sac's defaults)


@dataclass(frozen=True)
class SACHyper:
    """Hyper-parameters of the update (the paper's values by default: those of ``algo=fast_sac``,
    :class:`~r2r_toolkit.config.algos.FastSACOptions`, stated there once with units).

    Parameters
    ----------
    obs_dim, act_dim : int
        Observation and action sizes (7N + 1 and N on the web line).
    net_arch : tuple of int
        Hidden widths of the actor (and of both critics unless ``critic_arch`` is set).
    critic_arch : tuple of int or None
        Hidden widths of both critics; ``None``: ``net_arch`` (SB3, the paper).
    activation : str
        ``elu`` | ``relu`` | ``tanh``.
    learning_rate : float
        Adam step size of the critics (and of actor and log-temperature unless set below).
    actor_learning_rate : float or None
        Adam step size of the actor and the log-temperature (one optimiser); ``None``: as
        ``learning_rate`` (SB3, the paper).
    gamma : float
        Discount.
    tau : float
        Polyak factor of the target critics (every update).
    target_entropy : float or None
        ``None``: ``-act_dim``.
    init_log_alpha : float
        Initial log-temperature: ``log(algo.init_ent_coef)`` (SB3 ``ent_coef="auto"``: log 1 = 0).
    init_log_std : float
        Initial bias of the actor's log-std head (SB3: 0, a pre-tanh std of 1).
    hidden_gain, actor_out_gain, critic_out_gain : float
        Orthogonal-init gains.
    bf16 : bool
        Run the network arithmetic under CPU bfloat16 autocast (weights and Adam stay fp32). The
        resolved choice (fp32 here by default); ``algo.bf16=auto`` picks it per CPU
        (:func:`r2r_toolkit.training.fast_sac.run.resolve_bf16`).
    optimizer_impl : {"fused", "foreach", "default"}
        Which ``torch.optim.Adam`` implementation steps the parameters.
    engine : {"manual", "autograd"}
        ``manual``: the MLP backward passes written out (:mod:`.manual`), bf16 weight copies
        cast once per step; ``autograd``: the same update through torch autograd and autocast.
        Both give the same numbers in fp32 (tested).
    elu_kernel : {"auto", "c", "eager"}
        Manual engine: the C kernels of :mod:`.kernels` (fused ELU, the small update steps;
        ``auto`` falls back to the eager ops where no C compiler is found) or the eager ops.
        Equal to float tolerance (tested).
    anchor : (src, dst, zero) index tuples or None
        An anchored actor: its mean is ``m(s) - m(anchor(s))``, where ``anchor(s)`` is ``s`` with
        features ``dst`` set to features ``src`` and features ``zero`` set to 0 (on the web line:
        the state on its reference with no error and no residual, see
        :func:`r2r_toolkit.controllers.obs_transform.reference_anchor`), so the policy's action there
        is exactly 0 (the feed-forward). The log-std is the network's on ``s``. ``None``: SB3's actor.
    actor_polyak : float or None
        A Polyak-averaged copy of the actor, ``avg <- (1 - actor_polyak) avg + actor_polyak actor``
        after every actor update, is the deployed policy (evaluations, best and last models,
        exported actors); exploration and the update use the live actor. ``None``: the live actor
        is deployed (SB3, the paper).
    anchor_in_training : bool
        True: the anchored actor is trained (every update, exploration and the saved actor).
        False: training uses the plain actor and only the deterministic policy (evaluation, saved
        actors) is anchored: a calibration of the trained actor at deployment.
    amx : {"auto", "on", "off"}
        Manual engine in bf16 with the C kernels: the 256-wide hidden layers on Intel AMX
        (:mod:`.kernels`, ``amx_kernels.c``) where the CPU has it (``auto``), required (``on``)
        or never (``off``: ``torch.bmm``). The same bits either way (tested).
    """

    obs_dim: int
    act_dim: int
    net_arch: tuple[int, ...] = tuple(_OPTIONS.net_arch)
    activation: str = _OPTIONS.activation
    learning_rate: float = _OPTIONS.learning_rate
    actor_learning_rate: Optional[float] = _OPTIONS.actor_learning_rate
    gamma: float = _OPTIONS.gamma
    tau: float = _OPTIONS.tau
    target_entropy: Optional[float] = _OPTIONS.target_entropy
    init_log_alpha: float = math.log(_OPTIONS.init_ent_coef)
    init_log_std: float = _OPTIONS.init_log_std
    hidden_gain: float = _OPTIONS.hidden_gain
    actor_out_gain: float = _OPTIONS.actor_out_gain
    critic_out_gain: float = _OPTIONS.critic_out_gain
    bf16: bool = False
    optimizer_impl: str = _OPTIONS.optimizer_impl
    engine: str = _OPTIONS.engine
    elu_kernel: str = _OPTIONS.elu_kernel
    amx: str = _OPTIONS.amx
    adam_eps: float = field(default=1e-8)
    anchor: Optional[tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = None
    anchor_in_training: bool = True
    actor_polyak: Optional[float] = _OPTIONS.actor_polyak
    critic_arch: Optional[tuple[int, ...]] = None

    @property
    def entropy_target(self) -> float:
        return -float(self.act_dim) if self.target_entropy is None else float(self.target_entropy)


def _adam(params: Sequence[torch.Tensor], hp: SACHyper, lr: Optional[float] = None) -> torch.optim.Adam:
    kw = {"fused": {"fused": True}, "foreach": {"foreach": True}, "default": {}}
    if hp.optimizer_impl not in kw:
        raise ValueError(f"optimizer_impl={hp.optimizer_impl!r}: allowed fused, foreach, default")
    return torch.optim.Adam(list(params), lr=hp.learning_rate if lr is None else lr, eps=hp.adam_eps,
                            **kw[hp.optimizer_impl])


class BatchedSAC:
    """Actor, twin critics, targets, temperature and optimisers of E runs.

    Parameters
    ----------
    n_runs : int
        E.
    hp : SACHyper
    generators : sequence of torch.Generator, optional
        One per run, for the orthogonal initialisation (defaults: seeds 0..E-1).
    """

    def __init__(self, n_runs: int, hp: SACHyper, generators: Optional[Sequence[torch.Generator]] = None):
        self.E, self.hp = int(n_runs), hp
        E, A = self.E, hp.act_dim
        self.actor = BatchedMLP(E, (hp.obs_dim, *hp.net_arch, 2 * A), hp.activation)
        self.critic = BatchedMLP(2 * E, (hp.obs_dim + A, *(hp.critic_arch or hp.net_arch), 1), hp.activation)
        self.critic_target = BatchedMLP(2 * E, self.critic.sizes, hp.activation)
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        if generators is None:
            generators = [torch.Generator().manual_seed(e) for e in range(E)]
        self.actor.orthogonal_init(generators, hp.hidden_gain, hp.actor_out_gain, out_chunks=2)
        self.critic.orthogonal_init(generators, hp.hidden_gain, hp.critic_out_gain, groups_per_generator=2)
        if hp.init_log_std != 0.0:
            with torch.no_grad():
                self.actor.biases[-1][:, :, A:] = float(hp.init_log_std)
        self.critic_target.load(self.critic.state())
        self.log_alpha = torch.full((E,), float(hp.init_log_alpha), requires_grad=True)
        self.critic_opt = _adam(self.critic.parameters(), hp)
        self.actor_opt = _adam([*self.actor.parameters(), self.log_alpha], hp, hp.actor_learning_rate)
        self._actor_params = self.actor.parameters()
        self._critic_params = self.critic.parameters()
        self._target_params = self.critic_target.parameters()
        self.target_entropy = hp.entropy_target
        if hp.engine not in ENGINES:
            raise ValueError(f"engine={hp.engine!r}: allowed {', '.join(ENGINES)}")
        dtype = torch.bfloat16 if hp.bf16 else torch.float32
        self._w = {name: manual.MLPWeights(getattr(self, name), dtype, hp.elu_kernel,
                                           hp.amx if hp.engine == "manual" else "off")
                   for name in ("actor", "critic", "critic_target")}
        # acting (one row per run) in fp32 on the masters: a bf16 matmul of one row is several times slower than an
        # fp32 one on CPU, and the behaviour policy is then the actor itself
        self._w_act = (self._w["actor"] if dtype == torch.float32
                       else manual.MLPWeights(self.actor, torch.float32, hp.elu_kernel))
        manual_w = hp.engine == "manual"
        # the C Adam of the critics also does the targets' Polyak step (the critics do not change between
        # their Adam step and the end of the update, and the targets are not read in between: the same numbers)
        w_target = self._w["critic_target"]
        self._critic_step = engine.stepper(self.critic_opt, hp, self._w["critic"] if manual_w else None,
                                           polyak=(self._target_params, w_target.copies, hp.tau))
        self._actor_step = engine.stepper(self.actor_opt, hp, self._w["actor"] if manual_w else None, extra=1)
        if hp.actor_polyak is not None and not 0.0 < float(hp.actor_polyak) <= 1.0:
            raise ValueError(f"actor_polyak={hp.actor_polyak}: must be null or in (0, 1]")
        self._actor_avg = (None if hp.actor_polyak is None
                           else [p.detach().clone() for p in self._actor_params])

    # ------------------------------------------------------------------ pieces
    def _autocast(self):
        if self.hp.bf16:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    @staticmethod
    def _critic_input(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``concat(obs, act)`` (E, B, ·) repeated for both critics of each run: (2E, B, ·)."""
        E, B = obs.shape[0], obs.shape[1]
        x = torch.cat((obs, act), dim=-1)
        return x.unsqueeze(1).expand(E, 2, B, x.shape[-1]).reshape(2 * E, B, x.shape[-1])

    @staticmethod
    def _set_grads(params: Sequence[torch.Tensor], grads: Sequence[torch.Tensor]) -> None:
        for p, g in zip(params, grads, strict=True):
            p.grad = g

    def anchor_obs(self, obs: torch.Tensor) -> torch.Tensor:
        """``anchor(obs)`` (see :class:`SACHyper`): a copy of ``obs`` on its reference."""
        src, dst, zero = self.hp.anchor
        x = obs.clone()
        x[..., list(dst)] = obs[..., list(src)]
        x[..., list(zero)] = 0.0
        return x

    def _anchored(self, out: torch.Tensor, B: int) -> torch.Tensor:
        """Outputs of a forward over ``[x, anchor(x)]`` (2B rows) -> (G, B, 2N): mean minus the anchor's mean."""
        A = self.hp.act_dim
        res = out[:, :B].float().clone()
        res[..., :A] -= out[:, B:2 * B, :A].float()
        return res.to(out.dtype)

    @property
    def train_anchor(self):
        """The anchor of the trained actor (None where only the deployed policy is anchored)."""
        return self.hp.anchor if self.hp.anchor_in_training else None

    def actor_out(self, obs: torch.Tensor, deployed: bool = False) -> torch.Tensor:
        """The actor's output (mean, log-std) on ``obs`` through autograd (anchored where the
        trained actor is, or where ``deployed`` and the deployed policy is)."""
        if (self.hp.anchor if deployed else self.train_anchor) is None:
            return self.actor(obs).float()
        B = obs.shape[1]
        return self._anchored(self.actor(torch.cat((obs, self.anchor_obs(obs)), dim=1)), B)

    def _q(self, net: BatchedMLP, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """Both critics of every run: (E, B, ·) inputs -> (E, 2, B)."""
        return net(self._critic_input(obs, act)).view(obs.shape[0], 2, obs.shape[1]).float()

    def act(self, obs: torch.Tensor, eps: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Actions (E, B, N) for observations (E, B, obs_dim): ``tanh(mean)`` when ``eps`` is None."""
        if self.hp.engine == "manual":
            return engine.act(self, obs, eps)
        with torch.no_grad(), self._autocast():
            a, _ = squashed_gaussian(self.actor_out(obs, deployed=eps is None), eps, self.hp.act_dim)
        return a

    # ------------------------------------------------------------------ the update
    def update(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor, next_obs: torch.Tensor,
               done: torch.Tensor, eps: torch.Tensor, update_actor: bool = True) -> dict[str, torch.Tensor]:
        """One gradient step of every run.

        Parameters
        ----------
        obs, next_obs : torch.Tensor
            (E, B, obs_dim).
        action : torch.Tensor
            (E, B, N) stored actions in [-1, 1].
        reward : torch.Tensor
            (E, B).
        done : torch.Tensor
            (E, B) 1.0 where the transition *terminated* (not on a time-out).
        eps : torch.Tensor
            (2, E, B, N) standard normal noise: [0] for the actions on ``obs``, [1] for ``next_obs``.
        update_actor : bool
            False: step the critics (and their targets) only, actor and temperature unchanged
            (a critic burn-in; the returned actor loss is then computed but not applied).

        Returns
        -------
        dict of torch.Tensor
            Per-run (E,) ``ent_coef`` (before the step), ``ent_coef_loss``, ``critic_loss``,
            ``actor_loss``.
        """
        if self.hp.engine == "manual":
            out = engine.update(self, obs, action, reward, next_obs, done, eps, update_actor)
        else:
            out = self._autograd_update(obs, action, reward, next_obs, done, eps, update_actor)
        if update_actor and self._actor_avg is not None:
            with torch.no_grad():
                torch._foreach_lerp_(self._actor_avg, [p.detach() for p in self._actor_params],
                                     float(self.hp.actor_polyak))
        return out

    def _autograd_update(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
                         next_obs: torch.Tensor, done: torch.Tensor, eps: torch.Tensor,
                         update_actor: bool) -> dict[str, torch.Tensor]:
        """:meth:`update` through torch autograd (``engine="autograd"``)."""
        hp = self.hp
        alpha = self.log_alpha.detach().exp()  # (E,)
        # One autocast region up to the critic step, so each weight is cast to bf16 once.
        with self._autocast():
            critic_loss, _, act_pi, log_prob = self.critic_loss(obs, action, reward, next_obs, done, eps)
        ent_loss = -(self.log_alpha[:, None] * (log_prob.detach() + self.target_entropy)).mean(1)
        self._set_grads(self._critic_params, torch.autograd.grad(critic_loss.sum(), self._critic_params))
        self.critic_opt.step()

        with self._autocast():
            actor_loss = self.actor_loss(obs, act_pi, log_prob)
        if update_actor:
            params = [*self._actor_params, self.log_alpha]
            self._set_grads(params, torch.autograd.grad(actor_loss.sum() + ent_loss.sum(), params))
            self.actor_opt.step()

        with torch.no_grad():
            torch._foreach_mul_(self._target_params, 1.0 - hp.tau)
            torch._foreach_add_(self._target_params, self._critic_params, alpha=hp.tau)
        return {"ent_coef": alpha, "ent_coef_loss": ent_loss.detach(), "critic_loss": critic_loss.detach(),
                "actor_loss": actor_loss.detach()}

    def critic_loss(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor, next_obs: torch.Tensor,
                    done: torch.Tensor, eps: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The update's critic loss through autograd (step 2-3 of the module docstring).

        Returns ``critic_loss`` (E,), the actor's output on ``obs`` (E, B, 2N) and the
        reparameterised actions and log-probabilities on ``obs`` (noise ``eps[0]``), which
        :meth:`actor_loss` and the temperature loss use. Shapes as :meth:`update`.
        """
        hp, A = self.hp, self.hp.act_dim
        alpha = self.log_alpha.detach().exp()
        out = self.actor_out(obs)
        act_pi, log_prob = squashed_gaussian(out, eps[0], A)
        with torch.no_grad():
            next_act, next_log_prob = squashed_gaussian(self.actor_out(next_obs), eps[1], A)
            next_q = self._q(self.critic_target, next_obs, next_act).amin(1) - alpha[:, None] * next_log_prob
            target = reward + (1.0 - done) * hp.gamma * next_q
        q = self._q(self.critic, obs, action)
        return 0.5 * (q - target[:, None]).square().mean(2).sum(1), out, act_pi, log_prob

    def actor_loss(self, obs: torch.Tensor, act_pi: torch.Tensor, log_prob: torch.Tensor) -> torch.Tensor:
        """``mean(alpha log_prob - min_c Q_c(s, a_pi))`` per run (E,), through the current critics."""
        alpha = self.log_alpha.detach().exp()
        return (alpha[:, None] * log_prob - self._q(self.critic, obs, act_pi).amin(1)).mean(1)

    @contextlib.contextmanager
    def deployed_actor(self):
        """Within it, the actor is the deployed one: the Polyak average where ``actor_polyak`` is
        set (acting, saving and exporting read it), the live actor otherwise; restored after."""
        if self._actor_avg is None:
            yield
            return
        live = [p.detach().clone() for p in self._actor_params]
        with torch.no_grad():
            torch._foreach_copy_([p.detach() for p in self._actor_params], self._actor_avg)
        self._refresh_actor()
        try:
            yield
        finally:
            with torch.no_grad():
                torch._foreach_copy_([p.detach() for p in self._actor_params], live)
            self._refresh_actor()

    def _refresh_actor(self) -> None:
        self._w["actor"].refresh()
        if self._w_act is not self._w["actor"]:
            self._w_act.refresh()

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """Everything the update depends on (weights, targets, temperature, Adam moments)."""
        self.sync_optimizers()
        d = {"actor": self.actor.state(), "critic": self.critic.state(),
             "critic_target": self.critic_target.state(), "log_alpha": self.log_alpha.detach().clone(),
             "critic_opt": self.critic_opt.state_dict(), "actor_opt": self.actor_opt.state_dict()}
        if self._actor_avg is not None:
            d["actor_avg"] = [p.clone() for p in self._actor_avg]
        return d

    def load_state_dict(self, d: dict) -> None:
        if self._actor_avg is not None:
            if "actor_avg" not in d:
                raise KeyError("actor_avg: the state has no averaged actor (trained without actor_polyak)")
            with torch.no_grad():
                torch._foreach_copy_(self._actor_avg, [torch.as_tensor(x) for x in d["actor_avg"]])
        self.actor.load(d["actor"])
        self.critic.load(d["critic"])
        self.critic_target.load(d["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(d["log_alpha"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        for stepper in (self._critic_step, self._actor_step):
            engine.invalidate(stepper)
        self.refresh_weights()

    def sync_optimizers(self) -> None:
        """Bring the optimisers' step counts up to date (the C Adam advances its own count)."""
        for stepper in (self._critic_step, self._actor_step):
            engine.sync(stepper)

    def refresh_weights(self) -> None:
        """Re-read the parameters into the manual engine's weights (after changing them in place)."""
        for w in self._w.values():
            w.refresh()

    def run_actor(self, e: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Run ``e``'s actor layers as ``(W (in, out), b (out,))`` copies, for saving and export."""
        return [(w.detach()[e].clone(), b.detach()[e, 0].clone())
                for w, b in zip(self.actor.weights, self.actor.biases, strict=True)]
