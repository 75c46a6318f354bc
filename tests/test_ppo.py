"""rsl-rl PPO on the batched line: end to end, deterministic, and it learns something."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from r2r_toolkit.config import compose
from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.controllers.ppo_policy import PPOPolicyController
from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.training.ppo import PPOConfigError, nominal_score, train_ppo


def _cfg(*overrides):
    return compose(None, ["+plant=three_section", "+task=paper", "+algo=ppo", "+curriculum=three_phase",
                          "+seed=3", "algo.num_envs=16", "algo.num_steps_per_env=16",
                          "algo.max_iterations=2", "algo.save_interval=1", "algo.eval_episodes=1",
                          "algo.actor.hidden_dims=[32,32]", "algo.critic.hidden_dims=[32,32]",
                          *overrides])


class UniformRandom(Controller):
    name = "uniform"

    def __init__(self, plant, spec, seed=0):
        super().__init__(plant, spec)
        self.rng = np.random.default_rng(seed)

    def act(self, obs):
        return self.rng.uniform(-1.0, 1.0, self.n)


@pytest.mark.parametrize("view", ["centralised", "per_roller"])
def test_tiny_run_end_to_end(tmp_path, view):
    # 10-step episodes end inside the 16-step rollouts, so rsl-rl logs an episode reward
    s = train_ppo(_cfg(f"algo.view={view}", "algo.local_ratio=0.5", "task.max_steps=10"), tmp_path)
    curve = pd.read_csv(tmp_path / "learning_curve.csv")
    assert list(curve["iteration"]) == [0, 1]
    assert list(curve["env_steps"]) == [256, 512]  # line steps: 16 lines x 16 steps per iteration
    assert {"train_mean_reward", "learning_rate", "Loss_value", "curriculum_phase"} <= set(curve.columns)
    assert sorted(p.name for p in (tmp_path / "checkpoints").glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    ckpt = torch.load(tmp_path / "checkpoints" / "model_1.pt", weights_only=False)
    assert ckpt["iter"] == 1 and "actor_state_dict" in ckpt
    assert not list(tmp_path.rglob("*.diff")) and not list(tmp_path.rglob("*.tmp"))  # only our atomic writes
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert meta["view"] == view
    assert np.isfinite(s["eval"]["ppo_mean_episode_reward"])
    # the export is a Controller: it drives the Gymnasium env
    env = CentralisedR2REnv()
    ctl = PPOPolicyController(env.line.params, env.line.spec, tmp_path)
    obs, _ = env.reset(seed=0)
    a = ctl.act(obs)
    assert a.shape == (3,) and np.all(np.abs(a) <= 1.0)


def test_same_seed_same_run(tmp_path):
    train_ppo(_cfg("algo.eval_episodes=0"), tmp_path / "a")
    train_ppo(_cfg("algo.eval_episodes=0"), tmp_path / "b")
    ca, cb = (torch.load(tmp_path / r / "checkpoints" / "model_1.pt", weights_only=False)["actor_state_dict"]
              for r in ("a", "b"))
    assert all(torch.equal(ca[k], cb[k]) for k in ca)
    ra, rb = (pd.read_csv(tmp_path / r / "learning_curve.csv")["Loss_surrogate"] for r in ("a", "b"))
    assert ra.equals(rb)


def test_short_run_beats_uniform_random(tmp_path):
    """A deterministic 10-iteration run on 64 lines beats uniform random actions on nominal."""
    s = train_ppo(_cfg("algo.num_envs=64", "algo.num_steps_per_env=32", "algo.max_iterations=10",
                       "algo.save_interval=100", "algo.eval_episodes=3", "curriculum=vanilla"), tmp_path)
    env = CentralisedR2REnv()
    plant, spec = env.line.params, env.line.spec
    from r2r_toolkit.envs.factory import NOMINAL_REFERENCE

    random_score = nominal_score(UniformRandom(plant, spec), plant, spec, NOMINAL_REFERENCE, 3, 2024)
    assert s["eval"]["ppo_mean_episode_reward"] > random_score


def test_bad_options(tmp_path):
    with pytest.raises(PPOConfigError, match="algo.view='ring'"):
        train_ppo(_cfg("algo.view=ring"), tmp_path)
    with pytest.raises(PPOConfigError, match="algo.algorithm.lr"):
        train_ppo(_cfg("+algo.algorithm.lr=0.1"), tmp_path)
    if not torch.cuda.is_available():
        with pytest.raises(PPOConfigError, match="CUDA"):
            train_ppo(_cfg("algo.device=cuda"), tmp_path)


def _runner_from_run(cfg, run_dir, checkpoint):
    """A fresh rsl-rl runner with the run's checkpoint loaded (as a user would resume it)."""
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg, to_plain
    from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv
    from r2r_toolkit.training.ppo import rsl_rl_train_cfg, runner_class

    c = to_plain(cfg)
    env = R2RVecEnv(num_envs=8, view=c["algo"]["view"], seed=11, plant=plant_from_cfg(c["plant"]),
                    task=task_from_cfg(c["task"]))
    runner = runner_class()(env, rsl_rl_train_cfg(c["algo"], 1, str(run_dir / "unused.csv")), log_dir=None)
    runner.load(str(run_dir / "checkpoints" / checkpoint))
    return env, runner


@pytest.mark.parametrize("view", ["centralised", "per_roller"])
def test_export_equals_runner_inference_policy(tmp_path, view):
    """policy.pt (what r2r eval runs) gives the runner's inference actions, normaliser included."""
    cfg = _cfg(f"algo.view={view}", "algo.actor.obs_normalization=true", "algo.critic.obs_normalization=true",
               "algo.eval_episodes=0")
    train_ppo(cfg, tmp_path)
    env, runner = _runner_from_run(cfg, tmp_path, "model_1.pt")
    norm = runner.alg.get_policy().obs_normalizer
    assert int(norm.count) > 0 and float(norm.mean.abs().max()) > 1e-3  # a non-trivial normaliser
    policy = runner.get_inference_policy()
    ctl = PPOPolicyController(env.task.params, env.task.spec, tmp_path)
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        obs = env.get_observations()
        with torch.inference_mode():
            ref = policy(obs).reshape(env.lines, env.n).clamp(-1.0, 1.0).numpy()
        line_obs = env.task.observation().numpy()
        ours = np.stack([ctl.act(o) for o in line_obs])
        np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-6)
        env.step(0.3 * torch.randn(env.num_envs, env.num_actions, generator=gen))


def test_torch_env_score_equals_numpy_eval(tmp_path):
    """The exported policy scores the same on the batched torch line and through evaluation.rollout."""
    from r2r_toolkit.envs.factory import NOMINAL_REFERENCE
    from r2r_toolkit.evaluation.rollout import rollout
    from r2r_toolkit.task import reference_from_dict
    from r2r_toolkit.training.ppo import torch_score

    train_ppo(_cfg("algo.eval_episodes=0"), tmp_path)
    env = CentralisedR2REnv(reference=NOMINAL_REFERENCE, max_steps=80)
    plant, spec = env.line.params, env.line.spec
    ctl = PPOPolicyController(plant, spec, tmp_path)
    step = reference_from_dict({"tension": 30.0, "v0": 0.01, "steps": [
        {"time": 0.0, "section": 2, "value": 20.0, "target": "tension"},
        {"time": 0.5, "section": 2, "value": 40.0, "target": "tension"}]})
    for ref in (NOMINAL_REFERENCE, step):
        env.set_reference(ref)
        tr = rollout(env, ctl, 3, 2024)
        ours = torch_score(ctl.policy, plant, spec, ref, 3, 2024)
        np.testing.assert_allclose(ours, np.nansum(tr.reward, axis=1), rtol=1e-6, atol=1e-9)


def test_eval_curve_does_not_change_training(tmp_path):
    train_ppo(_cfg("algo.eval_interval=0", "algo.eval_episodes=1"), tmp_path / "a")
    s = train_ppo(_cfg("algo.eval_interval=1", "algo.eval_episodes=1"), tmp_path / "b")
    ca, cb = (torch.load(tmp_path / r / "checkpoints" / "model_1.pt", weights_only=False)["actor_state_dict"]
              for r in ("a", "b"))
    assert all(torch.equal(ca[k], cb[k]) for k in ca)
    curve = pd.read_csv(tmp_path / "b" / "eval_curve.csv")
    assert list(curve["iteration"]) == [1, 2] and list(curve["env_steps"]) == [256, 512]
    assert (curve["wall_s"].diff().dropna() > 0).all()
    # policy.pt is the row with the best validation score; its test score is the final evaluation's
    meta = json.loads((tmp_path / "b" / "policy.json").read_text())
    best = curve.loc[curve["validation_score"].idxmax()]
    assert meta["iteration"] == best["iteration"] and meta["validation_score"] == pytest.approx(best["validation_score"])
    assert best["score"] == pytest.approx(s["eval"]["ppo_mean_episode_reward"], rel=1e-6)
    assert (tmp_path / "b" / "policy_last.pt").is_file()
    assert not (tmp_path / "a" / "eval_curve.csv").exists()


def test_r2r_eval_controller_ppo(tmp_path):
    """`r2r eval controller=ppo checkpoint=<run dir>` scores the export; no checkpoint: exit 2."""
    import os
    import subprocess
    import sys

    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import TaskSpec

    train_ppo(_cfg("algo.eval_episodes=0"), tmp_path / "run")
    plant, spec = PlantParams(), TaskSpec()  # controller.model=best|last: policy.pt | policy_last.pt
    assert PPOPolicyController(plant, spec, tmp_path / "run").path.name == "policy.pt"
    assert PPOPolicyController(plant, spec, tmp_path / "run", model="last").path.name == "policy_last.pt"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("R2R_DEBUG", None)
    base = [sys.executable, "-m", "r2r_cli.main", "eval", "case=nominal", "controller=ppo", "case.n_episodes=2",
            "task.max_steps=60", "figures=false"]
    res = subprocess.run([*base, f"checkpoint={tmp_path / 'run'}", f"hydra.run.dir={tmp_path / 'ev'}"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert set(metrics) == {"ppo"} and np.isfinite(metrics["ppo"]["episode_reward"]["mean"])
    res = subprocess.run([*base, f"hydra.run.dir={tmp_path / 'ev2'}"], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 2 and "checkpoint" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = subprocess.run([*base, f"checkpoint={tmp_path / 'nothing'}", f"hydra.run.dir={tmp_path / 'ev3'}"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2 and "checkpoint" in res.stderr


def test_lr_final_decays_linearly(tmp_path):
    train_ppo(_cfg("algo.max_iterations=3", "algo.lr_final=1e-5", "algo.eval_episodes=0",
                   "algo.algorithm.learning_rate=1e-4"), tmp_path)
    lr = pd.read_csv(tmp_path / "learning_curve.csv")["learning_rate"].to_numpy()
    np.testing.assert_allclose(lr, [1e-4, 5.5e-5, 1e-5], rtol=1e-9)
    with pytest.raises(PPOConfigError, match="algo.lr_final"):
        train_ppo(_cfg("algo.lr_final=1e-5", "algo.algorithm.schedule=adaptive"), tmp_path / "b")


def test_resume_continues_from_the_last_checkpoint(tmp_path):
    """An interrupted run (its last checkpoint lost) resumes: same iterations, schedule and phase."""
    import shutil
    import subprocess
    import sys

    over = ("algo.max_iterations=4", "algo.save_interval=2", "algo.lr_final=1e-5", "algo.eval_interval=1",
            "algo.eval_episodes=1", "task.max_steps=10")
    full = tmp_path / "full"
    train_ppo(_cfg(*over), full)
    cut = tmp_path / "cut"
    shutil.copytree(full, cut)
    (cut / "checkpoints" / "model_3.pt").unlink()  # as if killed during the last iteration
    env = dict(__import__("os").environ, PYTHONHASHSEED="0")
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", f"resume={cut}"], capture_output=True,
                         text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "from iteration 3 of 4" in res.stderr
    a, b = (pd.read_csv(d / "learning_curve.csv") for d in (full, cut))
    assert list(b["iteration"]) == [0, 1, 2, 3]
    np.testing.assert_allclose(b["learning_rate"], a["learning_rate"], rtol=1e-12)  # the schedule went on
    assert list(b["curriculum_phase"]) == list(a["curriculum_phase"])  # so did the curriculum progress
    pd.testing.assert_frame_equal(a.iloc[:3], b.iloc[:3])  # rows before the checkpoint kept as they were
    ea, eb = (pd.read_csv(d / "eval_curve.csv") for d in (full, cut))
    assert list(eb["iteration"]) == [1, 2, 3, 4] and eb["wall_s"].is_monotonic_increasing
    pd.testing.assert_frame_equal(ea.iloc[:3], eb.iloc[:3])
    assert json.loads((cut / "summary.json").read_text())["iterations"] == 4
    ckpt = torch.load(cut / "checkpoints" / "model_3.pt", weights_only=False)
    assert ckpt["iter"] == 3
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "train", f"resume={tmp_path / 'none'}"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2 and "resume=" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_fixed_and_floored_std(tmp_path):
    """learn_std=false keeps the exploration std at init_std; min_std floors the learned std."""
    from rsl_rl.modules.distribution import GaussianDistribution

    from r2r_toolkit.config import to_plain
    from r2r_toolkit.training.ppo import rsl_rl_train_cfg

    train_ppo(_cfg("algo.actor.learn_std=false", "algo.actor.init_std=0.05", "algo.max_iterations=3"), tmp_path / "fix")
    std = pd.read_csv(tmp_path / "fix" / "learning_curve.csv")["Model_mean_policy_std"]
    assert np.allclose(std, 0.05, rtol=1e-5)
    train_ppo(_cfg("algo.max_iterations=3", "algo.actor.init_std=0.05", "algo.actor.learn_std=true"), tmp_path / "free")
    free = pd.read_csv(tmp_path / "free" / "learning_curve.csv")["Model_mean_policy_std"]
    assert not np.allclose(free.iloc[-1], 0.05, rtol=1e-5)  # the std does move when learned
    # the floor: rsl-rl's distribution built from our config, its parameter pushed below it
    algo = to_plain(_cfg("algo.actor.min_std=0.04", "algo.actor.init_std=0.05").algo)
    dist_cfg = dict(rsl_rl_train_cfg(algo, 1, str(tmp_path / "c.csv"))["actor"]["distribution_cfg"])
    dist_cfg.pop("class_name")
    dist = GaussianDistribution(3, **dist_cfg)
    with torch.no_grad():
        dist.log_std_param.fill_(np.log(0.01))
    dist.update(torch.zeros(5, 3))
    assert torch.allclose(dist.std, torch.tensor(0.04))
    from r2r_toolkit.config import ConfigError

    with pytest.raises(ConfigError, match="algo.actor.learn_std='maybe': must be true or false"):
        _cfg("algo.actor.learn_std=maybe")  # a typed field: refused when the config is composed
    with pytest.raises(PPOConfigError, match="algo.actor.learn_std='no'"):  # a plain dict is checked too
        rsl_rl_train_cfg({**algo, "actor": {**algo["actor"], "learn_std": "no"}}, 1, str(tmp_path / "c.csv"))
