"""The fast SAC: one update equals SB3's, lockstep runs equal single runs, training works."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper  # noqa: E402
from r2r_toolkit.training.fast_sac.sb3_bridge import SB3Streams, copy_from_sb3  # noqa: E402


def _sb3_model(n_sections: int = 3):
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    from r2r_toolkit.controllers.networks import orthogonal_init, policy_kwargs
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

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


@pytest.mark.parametrize(("optimizer_impl", "engine", "elu_kernel"),
                         [("fused", "manual", "auto"), ("fused", "manual", "eager"), ("fused", "autograd", "auto"),
                          ("default", "manual", "auto")])
def test_one_update_equals_sb3(optimizer_impl, engine, elu_kernel):
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    torch.set_num_threads(1)
    model = _sb3_model()
    n, obs_dim = 3, model.observation_space.shape[0]
    hp = SACHyper(obs_dim=obs_dim, act_dim=n, optimizer_impl=optimizer_impl, engine=engine, elu_kernel=elu_kernel)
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
    # Adam moves a weight whose gradient is below its eps by lr g / eps, so rounding noise in such a
    # gradient (a different summation order) moves it by a small fraction of a step: atol = 2 % of lr.
    for name in ("actor", "critic", "critic_target"):
        for a, b in zip(getattr(fast, name).parameters(), getattr(ref, name).parameters(), strict=True):
            torch.testing.assert_close(a.detach(), b.detach(), rtol=1e-5, atol=0.02 * hp.learning_rate, msg=name)
    torch.testing.assert_close(fast.log_alpha.detach(), ref.log_alpha.detach(), rtol=1e-6, atol=1e-7)



@pytest.mark.parametrize("engine", ["manual", "autograd"])
def test_training_loop_equals_sb3_learn(engine):
    """1,200 env steps of ``FastSACTrainer.train`` and of SB3's ``model.learn`` from the same
    weights, fed the same random streams, store the same transitions and end with the same
    weights: the warm-up, the time of the first update, acting, terminations, time-outs (done = 0
    and the real final observation) and 1,000 updates.

    The streams (``SB3Streams``): the env's and the warm-up's numpy generators seeded as SB3
    seeds its env and action space, a copy of torch's default generator for the policy noise
    (the same draws in the same order), and the replay indices SB3 drew. Tight hard limits and 150-step episodes make the
    random warm-up terminate a few times.

    Tolerance, from the arithmetic: the warm-up's transitions are the same numpy arithmetic on
    both sides (atol 1e-6, float32 output of a float64 plant). From the first update on, the two
    sides sum in different orders (``bmm`` or a fused kernel against SB3's ``addmm``, with or
    without FMA by CPU), and Adam turns a rounding-level difference in a near-zero gradient into
    up to 2 % of a learning-rate step (``test_one_update_equals_sb3``). Independent from update to
    update, these add up as a random walk: sqrt(U) * 0.02 * lr after U updates (1.9e-4 here) for
    a weight, and for the actions and states they produce. A different update (a wrong target,
    discount, temperature or draw) moves weights coherently, by up to lr per update (0.3 here)."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    from r2r_toolkit.controllers.networks import orthogonal_init, policy_kwargs
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    torch.set_num_threads(1)
    seed, L, K, B, net = 0, 200, 1200, 64, (64, 64)
    ref, task_kw = ReferenceDistribution(), {"max_steps": 150, "tension_hard_limits": (27.0, 33.0)}
    model = SAC("MlpPolicy", CentralisedR2REnv(reference=ref, **task_kw), learning_rate=3e-4, gamma=0.99,
                tau=0.005, batch_size=B, learning_starts=L, ent_coef="auto", seed=seed, device="cpu",
                policy_kwargs=policy_kwargs(list(net), "elu"))
    orthogonal_init(model.policy)
    model.set_logger(configure(None, []))
    tr = FastSACTrainer([RunSpec(seed, Curriculum("vanilla", (Phase(1.0, ref),)))], PlantParams(),
                        TaskSpec(**task_kw), verbose=0, net_arch=net, engine=engine,
                        schedule=Schedule(total_timesteps=K, learning_starts=L, batch_size=B, eval_freq=0,
                                          checkpoint_freq=0))
    copy_from_sb3(model, tr.sac)

    torch.manual_seed(99)
    streams = SB3Streams(model, tr, seed)
    model.learn(K)
    drawn = list(streams.indices)
    tr.train()

    rb, buf = model.replay_buffer, tr.buffer
    done = rb.dones[:K, 0] * (1 - rb.timeouts[:K, 0])
    assert len(drawn) == K - L and not streams.indices
    assert done.sum() >= 3 and rb.timeouts[:K, 0].sum() >= 2  # both kinds of episode end were exercised
    np.testing.assert_array_equal(buf.done[0].numpy(), done)
    walk = np.sqrt(K - L) * 0.02 * 3e-4  # the rounding random walk over K - L updates (docstring)
    pairs = ((buf.obs, rb.observations), (buf.action, rb.actions), (buf.next_obs, rb.next_observations),
             (buf.reward, rb.rewards))
    for ours, theirs in pairs:
        ours, theirs = ours[0].numpy(), theirs[:K, 0].reshape(ours[0].shape)
        np.testing.assert_allclose(ours[:L + 1], theirs[:L + 1], rtol=0, atol=1e-6)  # warm-up, first action
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=walk)
    ref_sac = BatchedSAC(1, tr.sac.hp)
    copy_from_sb3(model, ref_sac)
    for name in ("actor", "critic", "critic_target"):
        for a, b in zip(getattr(tr.sac, name).parameters(), getattr(ref_sac, name).parameters(), strict=True):
            torch.testing.assert_close(a.detach(), b.detach(), rtol=0, atol=walk, msg=name)
    torch.testing.assert_close(tr.sac.log_alpha.detach(), ref_sac.log_alpha.detach(), rtol=0, atol=walk)


def _trainer(seeds, total=600, out=None, **kw):
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    cur = Curriculum("two_phase", (Phase(0.5, ReferenceDistribution()),
                                   Phase(1.0, ReferenceDistribution((25.0, 35.0), (0.009, 0.011), 0.2))))
    sched = Schedule(total_timesteps=total, learning_starts=kw.pop("learning_starts", 200),
                     batch_size=kw.pop("batch_size", 32), eval_freq=kw.pop("eval_freq", 300), n_eval_episodes=2,
                     checkpoint_freq=kw.pop("checkpoint_freq", 300))
    return FastSACTrainer([RunSpec(s, cur) for s in seeds], PlantParams(), TaskSpec(), schedule=sched,
                          out_dir=out, verbose=0, net_arch=kw.pop("net_arch", (32, 32)), **kw)


def _params(tr, run):
    return [p.detach()[run if p.shape[0] == tr.E else slice(2 * run, 2 * run + 2)].clone()
            for net in (tr.sac.actor,) for p in net.parameters()] + \
           [p.detach()[2 * run:2 * run + 2].clone() for p in tr.sac.critic.parameters()]


def test_lockstep_runs_equal_single_runs():
    torch.set_num_threads(1)
    both = _trainer([5, 7])
    both.train()
    for run, seed in enumerate([5, 7]):
        alone = _trainer([seed])
        alone.train()
        for a, b in zip(_params(both, run), _params(alone, 0), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
        assert both.curves[run][-1]["eval_mean_reward"] == pytest.approx(
            alone.curves[0][-1]["eval_mean_reward"], rel=1e-4, abs=1e-6)


@pytest.mark.parametrize("bf16", [False, True])
def test_same_seed_same_numbers_and_resume(tmp_path, bf16):
    torch.set_num_threads(1)
    a = _trainer([3], out=tmp_path / "a", bf16=bf16)
    a.train()
    b = _trainer([3], bf16=bf16)
    b.train()
    for x, y in zip(_params(a, 0), _params(b, 0), strict=True):
        assert torch.equal(x, y)
    assert a.curves == [[{**r, "wall_time_s": a.curves[0][i]["wall_time_s"],
                          "steps_per_s": a.curves[0][i]["steps_per_s"]} for i, r in enumerate(b.curves[0])]]
    # resume from the step-300 checkpoint and finish: the same final weights
    import shutil
    shutil.rmtree(tmp_path / "a" / "checkpoints" / "step_600")
    (tmp_path / "a" / "checkpoints" / "latest.json").write_text('{"step": 300, "folder": "step_300"}')
    # the numpy export computes the deterministic action of the trained actor
    from r2r_toolkit.controllers.numpy_actor import NumpyActor

    obs = np.random.default_rng(1).normal(size=(4, a.obs_dim)).astype(np.float32)
    np.testing.assert_allclose(NumpyActor.load(tmp_path / "a" / "two_phase_s3" / "last_actor.npz")(obs),
                               a.sac.act(torch.from_numpy(obs)[None])[0].numpy(), rtol=1e-5, atol=1e-6)
    c = _trainer([3], out=tmp_path / "a", bf16=bf16)
    assert c.resume() and c.t == 300
    c.train()
    for x, y in zip(_params(a, 0), _params(c, 0), strict=True):
        assert torch.equal(x, y)


@pytest.mark.slow
def test_tiny_training_beats_random_and_writes_artefacts(tmp_path):
    import pandas as pd

    torch.set_num_threads(1)
    tr = _trainer([0], total=3000, out=tmp_path, learning_starts=500, batch_size=64, eval_freq=1000,
                  checkpoint_freq=1000, net_arch=(64, 64))
    summ = tr.train()[0]
    d = tmp_path / summ["run"]
    curve = pd.read_csv(d / "curve.csv")
    assert list(curve["timesteps"]) == [1000, 2000, 3000]
    assert (d / "best_model.pt").is_file() and (d / "last_model.pt").is_file()
    assert (tmp_path / "checkpoints" / "latest.json").is_file()
    # random policy on the same evaluation episodes
    rng = np.random.default_rng(0)
    line = tr.eval_lines[0]
    line.reset(np.random.default_rng(123))
    ret, alive = np.zeros(line.n_envs), np.ones(line.n_envs, bool)
    for _ in range(tr.spec.max_steps):
        res = line.step(rng.uniform(-1, 1, (line.n_envs, line.n)))
        ret += np.where(alive, res.reward, 0.0)
        alive &= ~(res.terminated | res.truncated)
    assert summ["best_eval_mean_reward"] > ret.mean() + 0.5, (summ, ret.mean())


def test_config_runs_are_seeds_times_curricula_and_bad_values_refused():
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.fast_sac.run import runs_from_cfg, validate_fast_sac

    cfg = compose("train", ["algo=fast_sac", "algo.seeds=[1,2]", "algo.curricula=[vanilla,three_phase]"])
    validate_fast_sac(cfg)
    runs = runs_from_cfg(cfg)
    assert [r.name for r in runs] == ["vanilla_s1", "vanilla_s2", "three_phase_s1", "three_phase_s2"]
    assert len(runs[2].curriculum.phases) == 3
    for bad, field in ((["algo.tau=0"], "algo.tau"), (["algo.curricula=[nope]"], "algo.curricula"),
                       (["algo.optimizer_impl=magic"], "algo.optimizer_impl")):
        with pytest.raises(ConfigError, match=field):
            validate_fast_sac(compose("train", ["algo=fast_sac", *bad]))


def test_bf16_update_close_to_fp32():
    torch.set_num_threads(1)
    obs, act, nxt, done, rew = _batch(22, 3)
    t = torch.as_tensor
    args = (t(obs)[None], t(act)[None], t(rew[:, 0])[None], t(nxt)[None], t(done[:, 0])[None],
            torch.randn(2, 1, 256, 3, generator=torch.Generator().manual_seed(0)))
    out = {}
    for bf16 in (False, True):
        sac = BatchedSAC(1, SACHyper(obs_dim=22, act_dim=3, bf16=bf16))
        out[bf16] = sac.update(*args)
    for key in ("critic_loss", "actor_loss", "ent_coef_loss"):
        assert out[True][key].item() == pytest.approx(out[False][key].item(), rel=0.03, abs=1e-3), key
    assert out[True]["critic_loss"].item() != out[False]["critic_loss"].item()  # bf16 really ran


@pytest.mark.parametrize("activation", ["elu", "relu", "tanh"])
def test_manual_engine_equals_autograd(activation):
    """The hand-written passes give autograd's update for E = 3 lockstep runs and each activation."""
    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(1)
    E, B, n, obs_dim = 3, 64, 3, 22
    obs, nxt = torch.randn(E, B, obs_dim, generator=g), torch.randn(E, B, obs_dim, generator=g)
    act = torch.rand(E, B, n, generator=g) * 2 - 1
    rew, done = torch.randn(E, B, generator=g) * 0.01, (torch.rand(E, B, generator=g) < 0.1).float()
    nets = {}
    for engine in ("manual", "autograd"):
        sac = BatchedSAC(E, SACHyper(obs_dim=obs_dim, act_dim=n, net_arch=(64, 64), activation=activation,
                                     engine=engine))
        for step in range(2):
            eps = torch.randn(2, E, B, n, generator=torch.Generator().manual_seed(step))
            out = sac.update(obs, act, rew, nxt, done, eps)
        nets[engine] = (sac, out)
    (m, out_m), (a, out_a) = nets["manual"], nets["autograd"]
    for key in out_m:
        torch.testing.assert_close(out_m[key], out_a[key], rtol=1e-5, atol=1e-7, msg=key)
    for name in ("actor", "critic", "critic_target"):
        for p, q in zip(getattr(m, name).parameters(), getattr(a, name).parameters(), strict=True):
            torch.testing.assert_close(p.detach(), q.detach(), rtol=1e-5, atol=2e-6, msg=name)
    torch.testing.assert_close(m.act(obs), a.act(obs))


def test_fused_bias_elu_kernel_equals_eager_ops():
    """The C kernel: fp32 within 2 ulp of ELU, bf16 rounded as the eager ops, specials kept."""
    from r2r_toolkit.training.fast_sac import kernels
    from r2r_toolkit.training.fast_sac.manual import _elu_forward

    lib = kernels.load()
    if lib is None:
        pytest.skip("no C compiler here: the engine uses the eager ops")
    g = torch.Generator().manual_seed(0)
    special = torch.tensor([0.0, -0.0, 1e-40, -1e-40, 1e-30, -1e-30, -1e-4, -50.0, -87.0, -88.0, -1e4, 3.0,
                            float("inf"), float("-inf"), float("nan")])  # 1e-40: denormal, kept (not flushed)
    ns = len(special)
    G, R, C = 3, 37, 1100  # C > 1024: the bf16 kernel's blocks
    z = torch.randn(G, R, C, generator=g) * 3
    z[0, 0, :ns] = special
    bias = torch.randn(G, 1, C, generator=g)
    bias[0, 0, :ns] = 0.0
    for dtype in (torch.float32, torch.bfloat16):
        x = z.to(dtype)
        ours = kernels.bias_elu_(lib, x.clone(), bias)
        pre = x.float() + bias  # the kernel adds in fp32
        ref = torch.nn.functional.elu(pre.double())
        s = ours[0, 0, :ns]
        assert torch.isnan(s[-1]) and s[-2].item() == -1.0 and s[-3].item() == float("inf")
        assert s[2].item() == x[0, 0, 2].item() != 0.0 and s[3].item() == 0.0  # a denormal kept, not flushed
        body = (slice(None), slice(1, None))
        if dtype == torch.float32:  # exp(z) - 1, as the eager kernel: within 2 ulp of max(|elu(z)|, 1)
            tol = 2 * torch.finfo(torch.float32).eps * ref[body].abs().clamp(min=1.0)
            assert ((ours[body].double() - ref[body]).abs() <= tol).all()
            torch.testing.assert_close(ours[body], _elu_forward(pre)[body], rtol=2e-7, atol=6e-8)
        else:
            assert torch.equal(ours[body], _elu_forward(pre)[body].to(dtype))
    # the backward: torch's elu_backward (from the result) and the bias gradient as the sum of it
    h = kernels.bias_elu_(lib, torch.randn(G, 2 * R, C, generator=g), bias)[:, :R]  # first rows of a tape
    gr = torch.randn(G, R, C, generator=g)
    for dtype in (torch.float32, torch.bfloat16):
        hd, gd = h.to(dtype)[:, :R], gr.to(dtype)
        ref = torch.ops.aten.elu_backward(gd, 1.0, 1.0, 1.0, True, hd)
        ours, gb = kernels.elu_backward_(lib, gd.clone(), h.to(dtype) if dtype == torch.float32 else hd)
        assert torch.equal(ours, ref)
        torch.testing.assert_close(gb, ref.sum(1, keepdim=True, dtype=torch.float32), rtol=1e-5, atol=1e-5)
        assert kernels.elu_backward_(lib, gd.clone(), hd, bias_grad=False)[1] is None
    # the casts: bit for bit torch's (round to nearest even; inf and NaN kept)
    x32 = torch.cat([torch.randn(10_001, generator=g) * 100, special, torch.tensor([3.0e38, -3.4e38, 1e-40])])
    b16 = kernels.copy_cast_(lib, torch.empty(x32.shape, dtype=torch.bfloat16), x32)
    assert torch.equal(b16[~torch.isnan(x32)], x32.to(torch.bfloat16)[~torch.isnan(x32)]) and torch.isnan(b16[-4])
    assert torch.equal(kernels.copy_cast_(lib, torch.empty(b16.shape), b16)[:-4], b16.float()[:-4])
    with pytest.raises(ValueError, match="contiguous"):
        kernels.bias_elu_(lib, torch.zeros(2, 4, 4).transpose(1, 2), torch.zeros(2, 1, 4))
    with pytest.raises(ValueError, match="bias"):
        kernels.bias_elu_(lib, torch.zeros(2, 4, 4), torch.zeros(2, 1, 3))


def test_elu_kernel_choice_is_checked():
    with pytest.raises(ValueError, match="elu_kernel='fast'"):
        BatchedSAC(1, SACHyper(obs_dim=22, act_dim=3, net_arch=(8,), elu_kernel="fast"))


def test_step_kernels_equal_eager_ops():
    """Each C kernel of the small update steps gives the eager ops' numbers (fp32 and bf16)."""
    from r2r_toolkit.training.fast_sac import kernels, manual
    from r2r_toolkit.training.fast_sac.nets import squashed_gaussian_with_tape

    lib = kernels.load()
    if lib is None:
        pytest.skip("no C compiler here: the engine uses the eager ops")
    g = torch.Generator().manual_seed(5)
    E, B, A, D, H = 2, 37, 3, 22, 70  # H not a multiple of 16: the vector tails
    close = dict(rtol=2e-6, atol=1e-6)
    # the head on the obs rows of a stacked actor output, noise in the trainer's (E, 2, B, A) layout
    out = torch.randn(E, 2 * B, 2 * A, generator=g) * 2
    out[0, :4, A:] = torch.tensor([-30.0, 5.0, 2.0, -20.0])[:, None]  # log-std outside, on the clamp
    eps = torch.randn(E, 2, B, A, generator=g).transpose(0, 1)
    ref = squashed_gaussian_with_tape(out[:, :B], eps[0], A)
    a, lp, std, in_range, lp_mean = kernels.squashed_gaussian(lib, out[:, :B], eps[0], A, True)
    # near |a| = 1, log(1 - a^2 + 1e-6) turns a 1-ulp difference of the two tanh into ~1e-4 (SB3 has it too)
    lp_close = dict(rtol=1e-5, atol=2e-4)
    for ours, theirs, tol in ((a, ref.action, close), (lp, ref.log_prob, lp_close), (std, ref.std, close),
                              (in_range, ref.in_range.float(), close), (lp_mean, ref.log_prob.mean(1), lp_close)):
        torch.testing.assert_close(ours, theirs, **tol)
    a2, lp2 = kernels.squashed_gaussian(lib, out[:, B:], eps[1], A, False)[:2]
    ref2 = squashed_gaussian_with_tape(out[:, B:], eps[1], A)
    torch.testing.assert_close(a2, ref2.action, **close)
    torch.testing.assert_close(lp2, ref2.log_prob, **lp_close)
    obs, nxt = torch.randn(E, B, D, generator=g), torch.randn(E, B, D, generator=g)
    q = torch.randn(2 * E, B, 1, generator=g)
    q[1, :3] = q[0, :3]  # ties between the two critics of run 0
    lp_, alpha = torch.randn(E, B, generator=g), torch.rand(E, generator=g)
    for dtype in (torch.float32, torch.bfloat16):
        x = torch.cat((obs, a), -1).unsqueeze(1).expand(E, 2, B, D + A).reshape(2 * E, B, D + A).to(dtype)
        assert torch.equal(kernels.critic_input(lib, obs, a, dtype), x)
        assert torch.equal(kernels.actor_input(lib, obs, nxt, dtype), torch.cat((obs, nxt), 1).to(dtype))
        g_x = torch.randn(2 * E, B, D + A, generator=g).to(dtype)
        glp = torch.rand(E, generator=g)
        g_act = g_x.float().view(E, 2, B, -1)[..., -A:].sum(1)
        torch.testing.assert_close(kernels.squashed_gaussian_backward(lib, a, std, eps[0], in_range, g_x, glp),
                                   manual.squashed_gaussian_backward(ref, g_act, glp[:, None, None]), **close)
        # a narrow output layer (the critics' 1, the actor's 2A) and the ELU before it
        h = torch.nn.functional.elu(torch.randn(2 * E, 2 * B, H, generator=g)).to(dtype)[:, :B]  # tape rows
        for N in (1, 2 * A):
            w, bias = torch.randn(2 * E, H, N, generator=g), torch.randn(2 * E, 1, N, generator=g)
            torch.testing.assert_close(kernels.dense_forward(lib, h, w, bias),  # another summation order
                                       torch.baddbmm(bias, h.float(), w), rtol=1e-5, atol=1e-5)
            go = torch.randn(2 * E, B, N, generator=g)
            grads = (torch.empty(2 * E, H, N), torch.empty(2 * E, 1, N), torch.empty(2 * E, 1, H))
            gz = kernels.dense_elu_backward(lib, h, w, go, grads)
            ref_gz = torch.ops.aten.elu_backward(go @ w.transpose(1, 2), 1.0, 1.0, 1.0, True, h.float()).to(dtype)
            torch.testing.assert_close(gz, ref_gz, rtol=1e-2 if dtype == torch.bfloat16 else 1e-5, atol=1e-5)
            torch.testing.assert_close(grads[0], torch.bmm(h.float().transpose(1, 2), go), rtol=1e-5, atol=1e-5)
            torch.testing.assert_close(grads[1], go.sum(1, keepdim=True), rtol=1e-5, atol=1e-5)
            torch.testing.assert_close(grads[2], gz.float().sum(1, keepdim=True), rtol=1e-5, atol=1e-5)
        with pytest.raises(ValueError, match="output width 17"):
            kernels.dense_forward(lib, h, torch.zeros(2 * E, H, 17), torch.zeros(2 * E, 1, 17))
    # target, losses and their gradients (amin's gradient split among ties)
    r, d = torch.randn(E, B, generator=g), (torch.rand(E, B, generator=g) < 0.2).float()
    y = kernels.sac_target(lib, q, lp_, alpha, r, d, 0.99)
    torch.testing.assert_close(y, r + (1 - d) * 0.99 * (q.view(E, 2, B).amin(1) - alpha[:, None] * lp_), **close)
    loss, gq = kernels.critic_loss_grad(lib, q, y)
    diff = q.view(E, 2, B) - y[:, None]
    torch.testing.assert_close(loss, 0.5 * diff.square().mean(2).sum(1), **close)
    torch.testing.assert_close(gq, (diff / B).reshape(2 * E, B, 1), **close)
    qv = q.view(E, 2, B).clone().requires_grad_(True)
    ref_loss = (alpha[:, None] * lp_ - qv.amin(1)).mean(1)
    (ref_g,) = torch.autograd.grad(ref_loss.sum(), qv)
    loss, gq = kernels.actor_loss_grad(lib, q, lp_, alpha)
    torch.testing.assert_close(loss, ref_loss.detach(), **close)
    torch.testing.assert_close(gq, ref_g.reshape(2 * E, B, 1), **close)
    assert gq[0, 0].item() == gq[1, 0].item() == pytest.approx(-0.5 / B)
    # Polyak with the bf16 copy in the same pass
    t, s = torch.randn(1000, generator=g), torch.randn(1000, generator=g)
    ref_t = t.clone().mul_(0.995).add_(s, alpha=0.005)
    copy = torch.empty(1000, dtype=torch.bfloat16)
    kernels.polyak_(lib, t, s, 0.005, copy)
    torch.testing.assert_close(t, ref_t, rtol=1e-6, atol=1e-7)
    assert torch.equal(copy, t.to(torch.bfloat16))
    with pytest.raises(ValueError, match="critic_loss_grad: q"):
        kernels.critic_loss_grad(lib, q[:, :5], y)


def test_c_adam_equals_torch_fused_adam():
    """``kernels.AdamStep`` against ``torch.optim.Adam(fused=True)``, bit for bit: 200 steps on gradients
    spanning 10 decades (some below eps), fp32 and bf16 gradients, sizes with and without a tail past
    the last multiple of 8 (where torch rounds exp_avg_sq differently), and the bf16 copy it writes."""
    from r2r_toolkit.training.fast_sac import kernels

    lib = kernels.load()
    if lib is None:
        pytest.skip("no C compiler")
    g = torch.Generator().manual_seed(0)
    sizes = (5000, 37, 1, 6, 16)
    ref = [torch.randn(n, generator=g).requires_grad_(True) for n in sizes]
    ours = [p.detach().clone() for p in ref]
    opt = torch.optim.Adam(ref, lr=3e-4, fused=True)
    m, v = [torch.zeros(n) for n in sizes], [torch.zeros(n) for n in sizes]
    copies = [torch.empty(sizes[0], dtype=torch.bfloat16), *([None] * (len(sizes) - 1))]
    step = kernels.AdamStep(lib, ours, m, v, copies)
    for t in range(1, 201):
        grads = [(torch.randn(n, generator=g) * torch.logspace(-10, 0, n)) for n in sizes]
        grads[0] = grads[0].to(torch.bfloat16)  # read as bf16 by the kernel
        for p, gr in zip(ref, grads, strict=True):
            p.grad = gr.float()
        opt.step()
        step.step(grads, 3e-4, 0.9, 0.999, 1e-8, t)
    for k, p in enumerate(ref):
        assert torch.equal(ours[k], p.detach()) and torch.equal(m[k], opt.state[p]["exp_avg"])
        assert torch.equal(v[k], opt.state[p]["exp_avg_sq"]), sizes[k]
    assert torch.equal(copies[0], ours[0].to(torch.bfloat16))
    with pytest.raises(ValueError, match="AdamStep: grad 1"):
        step.step([grads[0], torch.zeros(3), *grads[2:]], 3e-4, 0.9, 0.999, 1e-8, 201)
    with pytest.raises(ValueError, match="grads has 1 tensors, the parameters are 5"):
        step.step([grads[0]], 3e-4, 0.9, 0.999, 1e-8, 201)


@pytest.mark.parametrize("activation", ["elu", "relu"])
def test_bf16_c_adam_equals_torch_adam_over_updates(activation):
    """bf16, manual engine: the C Adam reading the bf16 weight gradients and writing the bf16
    copies gives the weights torch's Adam gives on the same gradients cast to fp32, over five
    updates (the first goes through ``opt.step()`` in both).

    Tolerance, from the arithmetic: after the first update the two sides' fp32 weights may differ
    in their last bits (FMA or not in the Adam step, by CPU), so a later bf16 copy of a weight or
    an activation can round to the neighbouring bf16 value, changing a gradient element by one
    bf16 ulp (2^-8 relative) and Adam's m / sqrt(v) by at most about two (2^-7). Each update moves
    a weight by at most lr times that: atol = updates * lr * 2^-7."""
    from r2r_toolkit.training.fast_sac import kernels
    from r2r_toolkit.training.fast_sac.engine import KernelAdam

    if kernels.load() is None:
        pytest.skip("no C compiler")
    torch.set_num_threads(1)
    obs, act, nxt, done, rew = _batch(22, 3)
    t = torch.as_tensor
    runs = {}
    for impl in ("fused", "default"):
        sac = BatchedSAC(2, SACHyper(obs_dim=22, act_dim=3, bf16=True, activation=activation, optimizer_impl=impl))
        assert isinstance(sac._critic_step, KernelAdam) == (impl == "fused")
        g = torch.Generator().manual_seed(1)
        for _ in range(5):
            eps = torch.randn(2, 2, 256, 3, generator=g)
            two = [t(x)[None].repeat(2, *([1] * x.ndim)) for x in (obs, act, rew[:, 0], nxt, done[:, 0])]
            sac.update(*two, eps)  # two runs on one batch
        runs[impl] = sac
    step_bound = 5 * sac.hp.learning_rate * 2.0 ** -7
    for name in ("actor", "critic", "critic_target"):
        for a, b in zip(getattr(runs["fused"], name).parameters(), getattr(runs["default"], name).parameters(),
                        strict=True):
            torch.testing.assert_close(a.detach(), b.detach(), rtol=0, atol=step_bound, msg=name)
    torch.testing.assert_close(runs["fused"].log_alpha.detach(), runs["default"].log_alpha.detach())
    w = runs["fused"]._w["critic"]
    assert torch.equal(w.flat_copy, runs["fused"].critic.flat.to(torch.bfloat16))  # the copies the C Adam wrote


def _amx_or_skip():
    from r2r_toolkit.training.fast_sac import kernels

    if kernels.load() is None or kernels.load_amx() is None:
        pytest.skip("no AMX here (or no C compiler): the engine uses torch.bmm")
    return kernels, kernels.load(), kernels.load_amx()


def test_amx_layers_equal_torch_bmm_and_c_kernels():
    """Each AMX call gives the bits of the torch.bmm + C kernel pair it replaces (bf16)."""
    kernels, lib, amx = _amx_or_skip()
    bf = torch.bfloat16
    g = torch.Generator().manual_seed(11)

    def rnd(*shape, scale=1.0):
        return (torch.randn(*shape, generator=g) * scale).to(bf)

    for G, R, K, N in ((1, 64, 64, 96), (2, 32, 96, 64)):
        x, w, b = rnd(G, 2 * R, K), rnd(G, K, N, scale=K ** -0.5), torch.randn(G, 1, N, generator=g)
        x[0, 0, :3] = torch.tensor([float("nan"), 1e4, -1e4])  # specials pass through as in the C kernel
        wv, wtv = torch.empty(G * K * N, dtype=bf), torch.empty(G * K * N, dtype=bf)
        kernels.amx_pack(amx, w, wv, wtv)
        first = x[:, :R]  # the first rows of a longer tape (a strided batch axis)
        h = kernels.amx_linear_elu(amx, first, wv, b)
        ref = kernels.bias_elu_(lib, torch.bmm(first, w), b)
        assert torch.equal(h.isnan(), ref.isnan()) and torch.equal(h.nan_to_num(), ref.nan_to_num())
        h = h.nan_to_num()
        gz, h_below = rnd(G, R, N, scale=0.1), rnd(G, 2 * R, K)[:, :R]  # h below: the first rows of a tape
        h_below[0, 0, :2] = torch.tensor([0.0, -1.0])
        gb, ref_gb = torch.empty(G, 1, K), torch.empty(G, 1, K)
        ours = kernels.amx_linear_t_elu_bwd(amx, gz, wtv, h_below, gb)
        ref = kernels.elu_backward_(lib, torch.bmm(gz, w.transpose(1, 2)), h_below, out=ref_gb)[0]
        assert torch.equal(ours, ref) and torch.equal(gb, ref_gb)
        for k_in in (K, 25):  # a hidden layer and a narrow input layer (zero-padded to 32 inside)
            xi = rnd(G, 2 * R, k_in)[:, :R]
            wi = rnd(G, k_in, N, scale=k_in ** -0.5)
            wiv = torch.empty(G * kernels.amx_packed_size(k_in, N), dtype=bf)
            kernels.amx_pack(amx, wi, wiv, None)
            assert torch.equal(kernels.amx_linear_elu(amx, xi, wiv, b), kernels.bias_elu_(lib, torch.bmm(xi, wi), b))
            out = torch.empty(G, k_in, N, dtype=bf)
            scratch = torch.empty(kernels.amx_scratch_size(R, k_in, N), dtype=bf)
            kernels.amx_weight_grad(amx, xi, gz, out, scratch)
            assert torch.equal(out, torch.bmm(xi.contiguous().transpose(1, 2), gz))
        for n_out in (6, N):  # an output layer (baddbmm's single rounding), narrow or not
            wo, bo = rnd(G, N, n_out, scale=N ** -0.5), rnd(G, 1, n_out)  # on h (G, R, N)
            wov = torch.empty(G * kernels.amx_packed_size(N, n_out), dtype=bf)
            kernels.amx_pack(amx, wo, wov, None)
            assert torch.equal(kernels.amx_linear_out(amx, h, wov, bo), torch.baddbmm(bo, h, wo).float())
        for k_in in (25, K):  # the input gradient of a first layer (bmm's rounding)
            wi = rnd(G, k_in, N, scale=k_in ** -0.5)
            wit = torch.empty(G * kernels.amx_packed_size(k_in, N), dtype=bf)
            kernels.amx_pack(amx, wi, None, wit)
            assert torch.equal(kernels.amx_linear_t(amx, gz, wit, k_in), torch.bmm(gz, wi.transpose(1, 2)))
    with pytest.raises(ValueError, match="multiples of 32"):
        kernels.amx_linear_elu(amx, rnd(1, 48, 64), torch.empty(64 * 64, dtype=bf), torch.zeros(1, 1, 64))
    with pytest.raises(ValueError, match="scratch"):
        kernels.amx_weight_grad(amx, rnd(1, 32, 64), rnd(1, 32, 64), torch.empty(1, 64, 64, dtype=bf),
                                torch.empty(10, dtype=bf))


def test_amx_training_is_bit_identical_to_torch_bmm():
    """Two lockstep runs in bf16 with the AMX layers (their outputs in reused buffers) and with
    torch.bmm: the same weights after 60 updates."""
    _amx_or_skip()
    states = []
    for amx in ("on", "off"):
        tr = _trainer([0, 1], total=140, learning_starts=80, bf16=True, amx=amx, net_arch=(64, 64, 64), batch_size=64)
        assert bool(tr.sac._w["critic"].amx_layers) == (amx == "on")
        tr.train()
        states.append(tr.sac.state_dict())
        if amx == "on":  # the AMX layers' activations and gradients live in buffers kept across updates
            ws = tr.sac._w["critic"]._workspace
            assert {k[0] for k in ws} == {"critic", "q_pi"}
            ptrs = {k: t.data_ptr() for k, t in ws.items()}
            tr._update()
            assert {k: t.data_ptr() for k, t in ws.items()} == ptrs
    for key in ("actor", "critic", "critic_target"):
        for a, b in zip(states[0][key], states[1][key], strict=True):
            assert torch.equal(a, b)
    assert torch.equal(states[0]["log_alpha"], states[1]["log_alpha"])


def test_amx_choice_is_checked():
    with pytest.raises(ValueError, match="amx='fast'"):
        BatchedSAC(1, SACHyper(obs_dim=22, act_dim=3, net_arch=(64,), bf16=True, amx="fast"))
    with pytest.raises(ValueError, match="amx=on needs bf16"):
        BatchedSAC(1, SACHyper(obs_dim=22, act_dim=3, net_arch=(64,), bf16=False, amx="on"))


def test_c_adam_step_count_reaches_the_optimizer_state():
    """The C Adam advances a Python count; state_dict() writes it into every step tensor."""
    tr = _trainer([0], total=260, learning_starts=200, bf16=True, eval_freq=0, checkpoint_freq=0)
    tr.train()
    st = tr.sac.state_dict()
    for key in ("critic_opt", "actor_opt"):
        assert {float(s["step"]) for s in st[key]["state"].values()} == {60.0}


def test_polyak_rounds_as_torch_and_fused_adam_polyak_equals_separate():
    """The C Polyak step gives torch's bits (mul_ then add_ with alpha), and doing it in the critics'
    C Adam pass gives the numbers of doing it after the actor step."""
    from r2r_toolkit.training.fast_sac import kernels

    lib = kernels.load()
    if lib is None:
        pytest.skip("no C compiler")
    g = torch.Generator().manual_seed(3)
    t, s = torch.randn(100_003, generator=g), torch.randn(100_003, generator=g)
    ref = t.clone().mul_(1 - 0.005).add_(s, alpha=0.005)
    ours, copy = t.clone(), torch.empty(t.shape, dtype=torch.bfloat16)
    kernels.polyak_(lib, ours, s, 0.005, copy)
    assert torch.equal(ours, ref) and torch.equal(copy, ref.to(torch.bfloat16))
    torch.set_num_threads(1)
    runs = []
    for fused in (True, False):
        for bf16 in (False, True):
            sac = BatchedSAC(2, SACHyper(obs_dim=22, act_dim=3, net_arch=(64, 64), bf16=bf16))
            assert sac._critic_step.polyak is not None
            if not fused:
                sac._critic_step.polyak = None
            gen = torch.Generator().manual_seed(0)
            for _ in range(4):
                batch = (torch.randn(2, 64, 22, generator=gen), torch.rand(2, 64, 3, generator=gen) * 2 - 1,
                         torch.randn(2, 64, generator=gen) * 0.01, torch.randn(2, 64, 22, generator=gen),
                         (torch.rand(2, 64, generator=gen) < 0.1).float())
                sac.update(*batch, torch.randn(2, 2, 64, 3, generator=gen))
            assert sac._critic_step.polyak_done == fused
            runs.append(sac)
    for a, b in zip(runs[:2], runs[2:], strict=True):
        for x, y in zip(a.critic_target.parameters(), b.critic_target.parameters(), strict=True):
            assert torch.equal(x, y)
        if a.hp.bf16:
            assert torch.equal(a._w["critic_target"].flat_copy, b._w["critic_target"].flat_copy)
