"""Copy weights between a Stable-Baselines3 SAC and one run of a :class:`BatchedSAC`.

Used by the equivalence tests and the benchmark: given the same weights, batch and noise, one
update of each must agree to float tolerance; :class:`SB3Streams` also gives a trainer run SB3's
random streams, so that whole training runs can be compared.
"""

from __future__ import annotations

from typing import Any

import torch

from r2r_toolkit.training.fast_sac.sac import BatchedSAC


def _linears(seq: Any) -> list[torch.nn.Linear]:
    return [m for m in seq if isinstance(m, torch.nn.Linear)]


@torch.no_grad()
def copy_from_sb3(model: Any, fast: BatchedSAC, run: int = 0) -> None:
    """Load SB3 SAC ``model``'s actor, critics, targets and log-temperature into run ``run``.

    The SB3 policy must have ``share_features_extractor=False`` (its SAC default), flat
    observations and the same ``net_arch`` for actor and critics.
    """
    actor = model.policy.actor
    layers = _linears(actor.latent_pi)
    for i, lin in enumerate(layers):
        fast.actor.weights[i][run].copy_(lin.weight.t())
        fast.actor.biases[i][run, 0].copy_(lin.bias)
    A = fast.hp.act_dim
    fast.actor.weights[-1][run, :, :A].copy_(actor.mu.weight.t())
    fast.actor.weights[-1][run, :, A:].copy_(actor.log_std.weight.t())
    fast.actor.biases[-1][run, 0, :A].copy_(actor.mu.bias)
    fast.actor.biases[-1][run, 0, A:].copy_(actor.log_std.bias)
    for net, sb3 in ((fast.critic, model.policy.critic), (fast.critic_target, model.policy.critic_target)):
        for c, qf in enumerate(sb3.q_networks):
            for i, lin in enumerate(_linears(qf)):
                net.weights[i][2 * run + c].copy_(lin.weight.t())
                net.biases[i][2 * run + c, 0].copy_(lin.bias)
    fast.log_alpha[run] = model.log_ent_coef.detach().reshape(())
    fast.refresh_weights()


class SB3Streams:
    """Feed run 0 of a :class:`~.trainer.FastSACTrainer` the random streams of an SB3 SAC's ``learn``.

    With the same initial weights (:func:`copy_from_sb3`), the trainer then takes the same
    decisions as SB3 does, up to float rounding: the env resets and the warm-up actions come
    from numpy generators seeded as SB3 seeds its env (``env.reset(seed=seed)``) and action
    space; policy and update noise from a copy of torch's default generator as it stands now
    (SB3 draws from the default generator; ours draws the same numbers in the same order); and
    the replay indices are the ones SB3 draws, recorded as it samples. Construct it just before
    the first ``model.learn`` call; then SB3 must run ahead of the trainer (``learn`` a chunk,
    then step the trainer over the same chunk). Used by the loop-equality test and by
    ``benchmarks/fast_sac.py --mode paired``.

    Parameters
    ----------
    model : stable_baselines3.SAC
        One env, flat observations, a replay buffer that has not wrapped around.
    trainer : FastSACTrainer
        One run (E = 1) on the same line and task as the model's env.
    seed : int
        The model's seed.
    """

    def __init__(self, model: Any, trainer: Any, seed: int) -> None:
        import collections

        from gymnasium.utils.seeding import np_random

        if trainer.E != 1:
            raise ValueError(f"SB3Streams: the trainer has {trainer.E} runs; it needs one")
        self.indices: collections.deque = collections.deque()
        get_samples = model.replay_buffer._get_samples

        def record(batch_inds, env=None):
            self.indices.append(batch_inds.copy())
            return get_samples(batch_inds, env)

        model.replay_buffer._get_samples = record
        self.generator = torch.Generator()
        self.generator.set_state(torch.get_rng_state())
        trainer.gen[0] = self.generator
        trainer.env_rng[0], trainer.act_rng[0] = np_random(seed)[0], np_random(seed)[0]
        trainer.obs[0] = trainer.lines[0].reset(trainer.env_rng[0])[0]
        buf = trainer.buffer

        def sample(_generators):
            if not self.indices:
                raise RuntimeError("SB3Streams: the trainer ran ahead of SB3 (no recorded replay indices left)")
            idx = torch.as_tensor(self.indices.popleft())
            for name in buf.FIELDS:
                torch.index_select(getattr(buf, name)[0], 0, idx, out=buf.out[name][0])
            return buf.out

        buf.sample = sample
