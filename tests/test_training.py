"""SB3 SAC training runs: artefacts, phase switches, resume after a kill, determinism, learning."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from r2r_toolkit.config import ConfigError, compose, plant_from_cfg, task_from_cfg

TINY = ["algo=sac", "algo.net_arch=[32,32]", "algo.learning_starts=100", "algo.batch_size=32", "algo.buffer_size=5000",
        "eval.n_episodes=1", "progress_bar=false", "verbose=0", "torch_threads=1"]


def tiny_cfg(*extra: str):
    return compose("train", TINY + list(extra))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from r2r_toolkit.training.sac import train

    out = tmp_path_factory.mktemp("run")
    cfg = tiny_cfg("algo.total_timesteps=600", "eval.freq=150", "checkpoint.freq=200", "seed=43",
                   "final_eval.n_episodes=2")
    summary = train(cfg, run_dir=str(out))
    return out, summary


def test_run_switches_phases_at_40_and_80_percent(tiny_run):
    out, summary = tiny_run
    assert summary["switches"] == [[240, 2], [480, 3]]
    curve = pd.read_csv(out / "learning_curve.csv")
    assert list(curve.columns) == ["timesteps", "phase", "eval_mean_reward", "eval_std_reward", "wall_time_s",
                                   "steps_per_s", "lqr_eval_reward", "feedforward_eval_reward"]
    # the baselines on the same selection episodes: one value per phase, the LQR above the feed-forward
    assert (curve["lqr_eval_reward"] > curve["feedforward_eval_reward"]).all()
    assert curve.groupby("phase")["lqr_eval_reward"].nunique().eq(1).all()
    assert curve["timesteps"].tolist() == [150, 300, 450, 600]
    assert curve["phase"].tolist() == [1, 2, 2, 3]


def test_run_writes_every_artefact(tiny_run):
    out, summary = tiny_run
    for name in ("config.yaml", "best_model.zip", "best_model.json", "last_model.zip", "learning_curve.csv",
                 "summary.json", "final_scores.json", "checkpoints/latest.json"):
        assert (out / name).is_file(), name
    assert list((out / "tb").glob("events.out.tfevents.*"))
    ckpt = out / "checkpoints" / json.loads((out / "checkpoints/latest.json").read_text())["path"]
    assert {p.name for p in ckpt.iterdir()} == {"model.zip", "replay_buffer.npz", "state.npz"}
    assert len(list((out / "checkpoints").glob("step_*"))) == 2  # keep=2
    best = json.loads((out / "best_model.json").read_text())
    curve = pd.read_csv(out / "learning_curve.csv")
    assert best["eval_mean_reward"] == pytest.approx(curve["eval_mean_reward"].max())
    scores = summary["final_scores"]
    assert set(scores) == {"nominal", "step"}
    for case in ("nominal", "step"):
        assert "summary" in scores[case], scores[case]
        assert np.isfinite(scores[case]["summary"]["tension_mae"]["mean"])
        assert (out / "final_eval" / case / "metrics.json").is_file()
        assert scores[case]["summary"]["tension_mae"]["n"] == 2


def test_checkpoint_loads_in_learned_controller(tiny_run):
    from r2r_toolkit.controllers.learned import SB3PolicyController
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    out, _ = tiny_run
    cfg = compose("train", [])
    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    env = CentralisedR2REnv(plant=plant, task=task)
    obs, _ = env.reset(seed=0)
    for ckpt in (out, out / "last_model.zip"):
        ctrl = SB3PolicyController(plant, task, checkpoint=str(ckpt))
        a = ctrl.act(obs)
        assert a.shape == (3,) and np.all(np.abs(a) <= 1)
        expected, _ = ctrl.model.predict(obs, deterministic=True)
        np.testing.assert_allclose(a, expected, rtol=0, atol=1e-7)
    with pytest.raises(ConfigError, match="no such file or run dir"):
        SB3PolicyController(plant, task, checkpoint=str(out / "missing"))


def test_controller_sac_scores_the_best_or_the_last_model(tiny_run):
    """``controller=sac controller.model=best|last`` on an SB3 run dir, and the learner's own choice."""
    from r2r_toolkit.controllers.factory import build_controller
    from r2r_toolkit.training.learners import SB3SAC

    out, _ = tiny_run
    paths = {}
    for model in ("best", "last"):
        cfg = compose("eval", ["controller=sac", f"checkpoint={out}", f"controller.model={model}"])
        ctrl = build_controller(cfg.controller, plant_from_cfg(cfg.plant), task_from_cfg(cfg.task), "sac")
        paths[model] = ctrl.path
        assert SB3SAC.evaluation(out, model) == ("sac", ctrl.path)
    assert paths == {"best": out / "best_model.zip", "last": out / "last_model.zip"}
    # the final scores of the run went through its learner: the best model
    scores = json.loads((out / "final_scores.json").read_text())
    assert all(res["model"] == str(out / "best_model.zip") for res in scores.values())


def test_r2r_eval_scores_a_run_dir(tiny_run, tmp_path):
    out, _ = tiny_run
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "eval", "controller=sac", f"checkpoint={out}",
                          "case=nominal", "case.n_episodes=1", "figures=false", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert np.isfinite(metrics["sac"]["tension_mae"]["mean"])
    bad = subprocess.run([sys.executable, "-m", "r2r_cli.main", "eval", "controller=sac",
                          f"checkpoint={tmp_path / 'missing'}"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_export_matches_sb3_predict(tiny_run):
    from r2r_toolkit.training.export import NumpyActor, export_policy, onnx_available

    out, _ = tiny_run
    rep = export_policy(str(out), n_verify=64)
    assert rep["numpy"]["max_abs_diff"] < 1e-5 and rep["torch"]["max_abs_diff"] < 1e-5
    if onnx_available():
        assert rep["onnx"]["max_abs_diff"] < 1e-5
    actor = NumpyActor.load(out / "export" / "actor.npz")
    assert actor(np.zeros(22, dtype=np.float32)).shape == (3,)


def test_orthogonal_init_gains():
    import torch

    from r2r_toolkit.training.sac import build_model, make_vec_env

    cfg = tiny_cfg("algo.net_arch=[64,64]")
    model = build_model(cfg, make_vec_env(cfg, None), seed=0)
    first = model.policy.actor.latent_pi[0].weight.detach()  # (64, 22): orthonormal columns * sqrt(2)
    np.testing.assert_allclose((first.T @ first).numpy(), 2.0 * np.eye(22), atol=1e-5)
    second = model.policy.actor.latent_pi[2].weight.detach()  # (64, 64): orthogonal * sqrt(2)
    np.testing.assert_allclose((second @ second.T).numpy(), 2.0 * np.eye(64), atol=1e-5)
    mu = model.policy.actor.mu.weight.detach()  # (3, 64)
    np.testing.assert_allclose((mu @ mu.T).numpy(), 1e-4 * np.eye(3), atol=1e-9)
    assert torch.all(model.policy.actor.latent_pi[0].bias == 0)
    for p, q in zip(model.policy.critic.parameters(), model.policy.critic_target.parameters(), strict=True):
        assert torch.equal(p, q)
    assert isinstance(model.policy.actor.latent_pi[1], torch.nn.ELU)
    assert model.target_entropy == -3.0


def _train_actions(seed: int, tmp: Path) -> np.ndarray:
    from r2r_toolkit.training.sac import train

    cfg = tiny_cfg("algo.total_timesteps=300", "eval.freq=1000", "checkpoint.freq=1000", f"seed={seed}",
                   "final_eval.enabled=false")
    train(cfg, run_dir=str(tmp))
    from stable_baselines3 import SAC

    model = SAC.load(tmp / "last_model.zip")
    obs = np.random.default_rng(0).uniform(-1, 1, size=(16, 22)).astype(np.float32)
    return model.predict(obs, deterministic=True)[0]


def test_same_seed_same_actions(tmp_path):
    a = _train_actions(7, tmp_path / "a")
    b = _train_actions(7, tmp_path / "b")
    c = _train_actions(8, tmp_path / "c")
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    t0 = time.time()
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"run ended before {path}: {proc.stderr.read() if proc.stderr else ''}")
        if time.time() - t0 > timeout:
            raise AssertionError(f"no {path} after {timeout} s")
        time.sleep(0.1)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_kill_and_resume_reaches_total(tmp_path, sig):
    out = tmp_path / "run"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    args = [sys.executable, "-m", "r2r_cli.main", "train", *TINY, "algo.total_timesteps=4000", "eval.freq=500",
            "checkpoint.freq=500", "final_eval.enabled=false", "seed=5", f"hydra.run.dir={out}"]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(out / "checkpoints" / "latest.json", proc)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (out / "summary.json").exists(), "the run finished before it was interrupted"
    done = json.loads((out / "checkpoints" / "latest.json").read_text())["timesteps"]
    assert 500 <= done < 4000
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", f"resume={out}"], env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] == 4000 and summary["switches"] == [[1600, 2], [3200, 3]]
    curve = pd.read_csv(out / "learning_curve.csv")
    assert curve["timesteps"].tolist() == list(range(500, 4001, 500))
    assert curve["phase"].tolist() == [1, 1, 1, 2, 2, 2, 3, 3]


def test_resume_needs_a_run_dir(tmp_path):
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", f"resume={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "not a training run dir" in res.stderr


def _td_error(model, batch) -> float:
    """Mean squared soft Bellman residual of both critics on a fixed batch (SAC's own target)."""
    import torch

    obs, act, rew, nxt, done = batch
    torch.manual_seed(0)
    with torch.no_grad():
        alpha = model.ent_coef_tensor if model.log_ent_coef is None else torch.exp(model.log_ent_coef.detach())
        a2, logp2 = model.actor.action_log_prob(nxt)
        q_next = torch.min(torch.cat(model.critic_target(nxt, a2), dim=1), dim=1, keepdim=True)[0]
        target = rew + (1 - done) * model.gamma * (q_next - alpha * logp2.reshape(-1, 1))
        return float(sum(((q - target) ** 2).mean() for q in model.critic(obs, act)) / 2)


def test_short_training_fits_critic_and_improves_actor():
    """500 SAC updates on a warm-up buffer: the critics' Bellman residual on a fixed batch must fall
    by half, and the trained actor must have a lower SAC actor loss (alpha log pi - min Q, under the
    final critics and temperature) than its own initial weights.

    (On this MDP a policy after a few thousand steps is still worse than random on the nominal
    case: the tension-error reward is in N^2 and SAC's early policies drift; see docs/training.md.)
    """
    import torch

    from r2r_toolkit.training.sac import build_model, make_vec_env, seed_everything

    cfg = tiny_cfg("algo.net_arch=[64,64]", "algo.learning_starts=1000", "algo.batch_size=64",
                   "curriculum=vanilla")
    seed_everything(3)
    model = build_model(cfg, make_vec_env(cfg, None), seed=3)
    model.learn(1000)  # warm-up only: uniform random actions, no update yet
    buf = model.replay_buffer
    idx = np.random.default_rng(0).integers(0, buf.size(), 256)
    t = lambda x: torch.as_tensor(x[idx, 0], dtype=torch.float32)  # noqa: E731
    batch = (t(buf.observations), t(buf.actions), t(buf.rewards)[:, None], t(buf.next_observations),
             (t(buf.dones) * (1 - t(buf.timeouts)))[:, None])
    before = _td_error(model, batch)
    import copy

    initial_actor = copy.deepcopy(model.actor)
    model.learn(500, reset_num_timesteps=False)
    after = _td_error(model, batch)
    assert after < 0.5 * before, (before, after)

    def actor_loss(actor) -> float:
        torch.manual_seed(0)
        with torch.no_grad():
            a, logp = actor.action_log_prob(batch[0])
            q = torch.min(torch.cat(model.critic(batch[0], a), 1), 1)[0]
            return float((torch.exp(model.log_ent_coef) * logp - q).mean())

    trained, initial = actor_loss(model.actor), actor_loss(initial_actor)
    assert trained < initial - 0.01, (trained, initial)


@pytest.mark.parametrize("algo,learner", [("sac", "SB3SAC"), ("fast_sac", "FastSAC"), ("residual_sac", "FastSAC"),
                                          ("ppo", "RslRlPPO")])
def test_resume_dispatches_on_the_saved_runs_learner(tmp_path, algo, learner):
    """`r2r train resume=<dir>` composes the default (apg) config; the saved run's learner decides."""
    from omegaconf import OmegaConf
    from r2r_cli.train_cmd import _learner

    saved = compose("train", [f"algo={algo}"])
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml({"algo": saved.algo}))
    cfg = compose("train", [f"resume={tmp_path}"])
    from r2r_toolkit.training import learners

    assert cfg.algo.label == "apg" and _learner(cfg) is getattr(learners, learner)
    # a run saved before _target_ named the learner resumes by its algo.name
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml({"algo": {"name": saved.algo.name}}))
    assert _learner(cfg) is getattr(learners, learner)


def test_unknown_learner_target_is_one_line():
    from r2r_toolkit.errors import ConfigError
    from r2r_toolkit.training.learners import learner_for

    with pytest.raises(ConfigError, match="algo._target_='nowhere.Learner': no such learner"):
        learner_for({"_target_": "nowhere.Learner"})
    with pytest.raises(ConfigError, match="algo.name='td3'"):
        learner_for({"name": "td3"})
