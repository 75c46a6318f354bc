"""rsl-rl PPO on the batched line: end to end, deterministic, and it learns something."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from r2r_toolkit.config import compose
from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.envs.centralised import CentralisedR2REnv
from r2r_toolkit.training.ppo import PPOConfigError, PPOPolicyController, nominal_score, train_ppo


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
    s = train_ppo(_cfg(f"algo.view={view}", "algo.local_ratio=0.5"), tmp_path)
    curve = pd.read_csv(tmp_path / "learning_curve.csv")
    assert list(curve["iteration"]) == [0, 1]
    assert list(curve["env_steps"]) == [256, 512]  # line steps: 16 lines x 16 steps per iteration
    assert {"Train_mean_reward", "Loss_value", "curriculum_phase"} <= set(curve.columns) or "Loss_value" in curve
    assert sorted(p.name for p in (tmp_path / "checkpoints").glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    ckpt = torch.load(tmp_path / "checkpoints" / "model_1.pt", weights_only=False)
    assert ckpt["iter"] == 1 and "actor_state_dict" in ckpt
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
