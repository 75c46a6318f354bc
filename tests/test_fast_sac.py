"""The fast SAC: one update equals SB3's, lockstep runs equal single runs, training works."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper  # noqa: E402
from r2r_toolkit.training.fast_sac.sb3_bridge import copy_from_sb3  # noqa: E402


def _sb3_model(n_sections: int = 3):
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.training.networks import orthogonal_init, policy_kwargs

    env = CentralisedR2REnv(n_sections=n_sections)
    model = SAC("MlpPolicy", env, learning_rate=3e-4, gamma=0.99, tau=0.005, batch_size=256,
                learning_starts=0, ent_coef="auto", policy_kwargs=policy_kwargs([256] * 3, "elu"),
                seed=3, device="cpu")
    orthogonal_init(model.policy)
    model.set_logger(configure(None, []))
    return model


def _batch(obs_dim: int, n: int, B: int = 256, seed: int = 0):
    g = np.random.default_rng(seed)
    obs = g.normal(size=(B, obs_dim)).astype(np.float32)
    nxt = g.normal(size=(B, obs_dim)).astype(np.float32)
    act = g.uniform(-1, 1, size=(B, n)).astype(np.float32)
    rew = g.normal(0.005, 0.01, size=(B, 1)).astype(np.float32)
    done = (g.random((B, 1)) < 0.1).astype(np.float32)
    return obs, act, nxt, done, rew


@pytest.mark.parametrize("optimizer_impl", ["fused", "default"])
def test_one_update_equals_sb3(optimizer_impl):
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    torch.set_num_threads(1)
    model = _sb3_model()
    n, obs_dim = 3, model.observation_space.shape[0]
    hp = SACHyper(obs_dim=obs_dim, act_dim=n, optimizer_impl=optimizer_impl)
    fast = BatchedSAC(1, hp)
    copy_from_sb3(model, fast)
    obs, act, nxt, done, rew = _batch(obs_dim, n)
    t = torch.as_tensor
    samples = ReplayBufferSamples(t(obs), t(act), t(nxt), t(done), t(rew))
    model.replay_buffer.sample = lambda *a, **k: samples  # the same batch for both
    for _ in range(2):  # two steps: the second also checks the Adam moments carried over
        torch.manual_seed(123)
        model.train(gradient_steps=1, batch_size=256)
        logged = dict(model.logger.name_to_value)
        torch.manual_seed(123)
        eps = torch.stack([torch.randn(256, n), torch.randn(256, n)])[:, None]  # SB3's draw order
        out = fast.update(t(obs)[None], t(act)[None], t(rew[:, 0])[None], t(nxt)[None], t(done[:, 0])[None], eps)
        for key in ("ent_coef", "ent_coef_loss", "critic_loss", "actor_loss"):
            assert out[key].item() == pytest.approx(logged[f"train/{key}"], rel=1e-5, abs=1e-7), key
    ref = BatchedSAC(1, hp)
    copy_from_sb3(model, ref)  # SB3's new weights, in our layout
    for name in ("actor", "critic", "critic_target"):
        for a, b in zip(getattr(fast, name).parameters(), getattr(ref, name).parameters()):
            torch.testing.assert_close(a.detach(), b.detach(), rtol=1e-5, atol=2e-6, msg=name)
    torch.testing.assert_close(fast.log_alpha.detach(), ref.log_alpha.detach(), rtol=1e-6, atol=1e-7)
