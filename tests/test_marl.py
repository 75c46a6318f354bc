"""The multi-agent learners: both line backends agree, the policy file acts as the trained actor,
decentralised execution on any line length, end to end from the CLI, resume, bad options."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import torch

from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
from r2r_toolkit.controllers.marl import MARLController, MARLPolicyError, PerRollerPolicy, local_anchor
from r2r_toolkit.task import ReferenceDistribution, local_observation
from r2r_toolkit.training.marl.lines import BatchedRollers, PettingZooRollers
from r2r_toolkit.training.marl.nets import GroupMLP
from r2r_toolkit.training.marl.policy import Views, save_policy
from r2r_toolkit.training.marl.ppo import PPOUpdate
from r2r_toolkit.training.marl.run import check_options
from r2r_toolkit.training.marl.sac import SACUpdate
from tests.cli_runner import run_cli

TINY = ["algo.total_timesteps=1024", "algo.num_lines=4", "algo.num_steps=64", "algo.eval_every=512",
        "algo.selection_episodes=2", "algo.learning_starts=256", "algo.batch_size=96", "algo.net_arch=[16,16]",
        "algo.checkpoint_every=512", "final_eval.n_episodes=1", "task.max_steps=100", "progress_bar=false"]


def _line(plant="three_section"):
    cfg = compose("train", [f"plant={plant}"])
    return plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)


def _opts(**over):
    cfg = compose("train", ["algo=mappo", "algo.net_arch=[16,16]"])
    o = dict(__import__("omegaconf").OmegaConf.to_container(cfg.algo, resolve=True))
    o.update(over)
    return o


def test_backends_agree_step_for_step():
    """One line through the PettingZoo env equals one line of the batched torch line (float64)."""
    plant, spec = _line()
    ref = ReferenceDistribution(step_probability=1.0)
    a = BatchedRollers(plant, spec, ref, 1, 0.3, np.random.default_rng(5), dtype=torch.float64)
    b = PettingZooRollers(plant, spec, ref, 1, 0.3, np.random.default_rng(5))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(spec.max_steps + 20):  # through one episode end and reset
        act = torch.as_tensor(rng.uniform(-0.05, 0.05, (1, plant.n_sections)), dtype=torch.float32)
        sa, sb = a.step(act), b.step(act)
        for f in ("local", "state", "final_local", "reward", "line_reward"):
            np.testing.assert_allclose(getattr(sa, f).float().numpy(), getattr(sb, f).float().numpy(),
                                       rtol=1e-4, atol=1e-5, err_msg=f)
        assert bool(sa.truncated) == bool(sb.truncated) and bool(sa.terminated) == bool(sb.terminated)
        ends += int(sa.truncated)
    assert ends == 1


def test_per_agent_groups_are_separate_networks():
    g = torch.Generator().manual_seed(0)
    net = GroupMLP([12, 8, 1], 3, "tanh", 1.0, g)
    x = torch.randn(5, 3, 12)
    out = net(x)
    for i in range(3):
        one = GroupMLP([12, 8, 1], 1, "tanh", 1.0, g)
        with torch.no_grad():
            for wa, wb, ba, bb in zip(one.weights, net.weights, one.biases, net.biases, strict=True):
                wa.copy_(wb[i:i + 1])
                ba.copy_(bb[i:i + 1])
        torch.testing.assert_close(one(x[:, i:i + 1]), out[:, i:i + 1])


@pytest.mark.parametrize("update", ["ppo", "sac"])
@pytest.mark.parametrize("sharing", ["shared", "per_agent"])
@pytest.mark.parametrize("anchored", [True, False])
def test_policy_file_acts_as_the_trained_actor(tmp_path, update, sharing, anchored):
    plant, spec = _line()
    o = _opts(update=update, sharing=sharing, activation="elu" if update == "sac" else "tanh")
    view = Views(spec, 3, 0.05, 1e-4, central=True, anchored=anchored)
    cls = PPOUpdate if update == "ppo" else SACUpdate
    up = cls(o, [view], 1 if sharing == "shared" else 3, lambda r: r, torch.Generator().manual_seed(1))
    with torch.no_grad():  # a trained-looking head, not the near-zero initial one
        for w in up.policy_mlp().weights:
            w.mul_(3.0)
    rng = np.random.default_rng(2)
    obs = rng.normal(0, 0.02, (7, 22)).astype(np.float32)
    local = local_observation(obs, 3)
    with torch.no_grad():
        want = up.deterministic(view.actor(torch.from_numpy(local))).squeeze(-1).numpy()
    meta = {"update": update}
    save_policy(tmp_path / "p.npz", up.policy_mlp(), up.squash, view.local_tf, meta,
                spec.error_gain if anchored else None)
    pol = PerRollerPolicy(tmp_path / "p.npz")
    np.testing.assert_allclose(pol(local), want, rtol=1e-5, atol=1e-6)
    assert np.abs(want).max() > 1e-3  # the check compares actions, not zeros
    on_ref = local_anchor(local, spec.error_gain)
    if anchored:  # exactly the feed-forward on the reference
        assert np.all(pol(on_ref) == 0.0)


def test_controller_runs_a_shared_policy_on_any_line(tmp_path):
    plant, spec = _line()
    for sharing, groups in (("shared", 1), ("per_agent", 3)):
        view = Views(spec, 3, 0.05, 1e-4, central=False, anchored=True)
        up = PPOUpdate(_opts(sharing=sharing, critic="local"), [view], groups, lambda r: r,
                       torch.Generator().manual_seed(0))
        save_policy(tmp_path / f"{sharing}.npz", up.policy_mlp(), up.squash, view.local_tf, {}, spec.error_gain)
    for name in ("six_section", "nonuniform_four"):
        p6, s6 = _line(name)
        c = MARLController(p6, s6, tmp_path / "shared.npz")
        assert c.act(np.zeros(7 * p6.n_sections + 1, np.float32)).shape == (p6.n_sections,)
        with pytest.raises(MARLPolicyError, match="per-agent policy has 3"):
            MARLController(p6, s6, tmp_path / "per_agent.npz")
    assert MARLController(plant, spec, tmp_path / "per_agent.npz").act(np.zeros(22, np.float32)).shape == (3,)


@pytest.mark.parametrize("bad, match", [
    ({"update": "a2c"}, "algo.update='a2c'"),
    ({"local_ratio": 1.5}, "algo.local_ratio=1.5"),
    ({"num_lines": 0}, "algo.num_lines=0"),
    ({"net_arch": []}, "algo.net_arch"),
    ({"anchor": "yes"}, "algo.anchor='yes'"),
    ({"env_backend": "gym"}, "algo.env_backend='gym'"),
])
def test_bad_options_one_line(bad, match):
    from r2r_toolkit.training.marl.run import MARLConfigError

    with pytest.raises(MARLConfigError, match=match.replace("[", r"\[")) as err:
        check_options(_opts(**bad))
    assert "\n" not in str(err.value)


def test_bad_options_from_the_cli(tmp_path):
    code, _, err = run_cli(["train", "algo=mappo", "algo.gamma=2", f"hydra.run.dir={tmp_path}"])
    assert code == 2 and "algo.gamma=2" in err and "Traceback" not in err
    code, _, err = run_cli(["train", "algo=mappo", "algo.plants=[three_section,six_section]",
                            f"hydra.run.dir={tmp_path}"])
    assert code == 2 and "algo.critic=local" in err


def _train(tmp_path, algo, *over):
    run = tmp_path / algo
    code, out, err = run_cli(["train", f"algo={algo}", "seed=3", *TINY, *over, f"hydra.run.dir={run}"])
    assert code == 0, err[-3000:]
    return run, out


@pytest.mark.parametrize("algo", ["mappo", pytest.param("ippo", marks=pytest.mark.slow), "isac",
                                  pytest.param("masac", marks=pytest.mark.slow)])
def test_cli_end_to_end(tmp_path, algo):
    """`r2r train algo=<it>` writes the run folder; its final table has both models beside LQR and
    MPC; `r2r eval controller=marl` scores it beside PI and the LQR."""
    run, out = _train(tmp_path, algo)
    for f in ("config.yaml", "curve.csv", "summary.json", "best_policy.npz", "last_policy.npz", "final_scores.json"):
        assert (run / f).is_file(), f
    curve = pd.read_csv(run / "curve.csv")
    assert list(curve["timesteps"])[-1] == json.loads((run / "summary.json").read_text())["env_steps"]
    for b in ("pi", "lqr", "feedforward"):  # scored once on the fixed selection episodes
        assert curve[f"{b}_eval_reward"].nunique() == 1
    scores = json.loads((run / "final_scores.json").read_text())
    assert set(scores) == {"nominal", "step"}
    assert set(scores["step"]["models"]) == {"best", "last"} and set(scores["step"]["baselines"]) == {"lqr", "mpc"}
    assert "marl_last" in out
    code, out, err = run_cli(["eval", "case=nominal", "controllers=[marl,pi,lqr]", f"checkpoint={run}",
                              "case.n_episodes=1", "task.max_steps=100", f"hydra.run.dir={tmp_path / 'ev'}"])
    assert code == 0, err[-2000:]
    assert "marl" in out and "pi" in out


def test_pettingzoo_backend_trains(tmp_path):
    run, _ = _train(tmp_path, "mappo", "algo.env_backend=pettingzoo", "final_eval.enabled=false")
    assert json.loads((run / "summary.json").read_text())["env_backend"] == "pettingzoo"


@pytest.mark.parametrize("algo", ["mappo", "isac"])
def test_resume_gives_the_uninterrupted_run(tmp_path, algo):
    """A run that lost its last checkpoint resumes from the one before and ends as the full run did."""
    full, _ = _train(tmp_path, algo, "final_eval.enabled=false")
    cut = tmp_path / "cut"
    shutil.copytree(full, cut)
    ckpts = sorted((cut / "checkpoints").glob("step_*.npz"))
    assert len(ckpts) == 2
    ckpts[-1].unlink()
    (cut / "last_policy.npz").unlink()
    code, _, err = run_cli(["train", f"resume={cut}"])
    assert code == 0, err[-2000:]
    assert "[resume]" in err
    pd.testing.assert_frame_equal(pd.read_csv(full / "curve.csv").drop(columns="wall_s"),
                                  pd.read_csv(cut / "curve.csv").drop(columns="wall_s"))
    a, b = (np.load(d / "last_policy.npz") for d in (full, cut))
    for k in a.files:
        if k != "meta":
            np.testing.assert_array_equal(a[k], b[k])


def test_same_seed_same_run(tmp_path):
    a, _ = _train(tmp_path / "a", "mappo", "final_eval.enabled=false")
    b, _ = _train(tmp_path / "b", "mappo", "final_eval.enabled=false")
    pd.testing.assert_frame_equal(pd.read_csv(a / "curve.csv").drop(columns="wall_s"),
                                  pd.read_csv(b / "curve.csv").drop(columns="wall_s"))


def test_export_verifies_numpy_torch_and_onnx(tmp_path):
    """`r2r export` of a multi-agent run: policy.npz and policy.onnx, equal to the controller's policy,
    the ONNX graph on three and on six rollers."""
    pytest.importorskip("onnxruntime")
    plant, spec = _line()
    view = Views(spec, 3, 0.05, 1e-4, central=False, anchored=True)
    up = SACUpdate(_opts(update="sac", critic="local", activation="elu"), [view], 1, lambda r: r,
                   torch.Generator().manual_seed(4))
    with torch.no_grad():
        for w in up.policy_mlp().weights:
            w.mul_(3.0)
    run = tmp_path / "run"
    run.mkdir()
    save_policy(run / "best_policy.npz", up.policy_mlp(), up.squash, view.local_tf, {}, spec.error_gain)
    code, out, err = run_cli(["export", f"checkpoint={run}", f"out_dir={tmp_path / 'exp'}"])
    assert code == 0, err[-2000:]
    rep = json.loads((tmp_path / "exp" / "export.json").read_text())
    assert rep["onnx"]["max_abs_diff"] < 1e-5 and rep["onnx"]["six_rollers_max_abs_diff"] < 1e-5
    import onnxruntime as ort

    sess = ort.InferenceSession(str(tmp_path / "exp" / "policy.onnx"), providers=["CPUExecutionProvider"])
    local = local_observation(np.random.default_rng(0).normal(0, 0.01, (4, 29)).astype(np.float32), 4)
    np.testing.assert_allclose(sess.run(None, {"local": local})[0], PerRollerPolicy(run / "best_policy.npz")(local),
                               atol=1e-5)


@pytest.mark.slow
def test_trains_on_a_mix_of_line_lengths(tmp_path):
    run, _ = _train(tmp_path, "isac", "algo.plants=[three_section,six_section]", "final_eval.enabled=false")
    summary = json.loads((run / "summary.json").read_text())
    assert summary["lines"] == [3, 6]
    assert summary["env_steps"] == 1024  # four lines of each length per step


@pytest.mark.slow
def test_ablate_local_ratio_trains_scores_and_tables(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["ablate", "ablation=local_ratio", "algo=isac", "only=[own]", "seed=5", *TINY, f"ablate_dir={sweep}"]
    code, out, err = run_cli(args)
    assert code == 0, err[-2000:]
    scores = json.loads((sweep / "own_s5" / "final_scores.json").read_text())
    assert set(scores) == {"nominal", "step"}
    cfg = __import__("omegaconf").OmegaConf.load(sweep / "own_s5" / "config.yaml")
    assert cfg.algo.local_ratio == 1.0 and cfg.algo.name == "isac"


def test_pi_base_is_the_pi_controller_and_a_zero_residual_on_it_is_pi(tmp_path):
    """algo.base=pi: the torch PI loops equal conf/controller/pi's PIController step for step, and a
    policy that outputs zero residual scores exactly as the PI does in the harness."""
    from r2r_toolkit.controllers.factory import build_controller, controller_yaml
    from r2r_toolkit.task import LineTask
    from r2r_toolkit.training.marl.base import PIBase, pi_gains

    plant, spec = _line()
    line = LineTask(plant, spec, ReferenceDistribution(step_probability=1.0, tension_range=(20.0, 40.0)), n_envs=2)
    obs = line.reset(np.random.default_rng(1))
    pis = [build_controller(controller_yaml("pi"), plant, spec, "pi") for _ in range(2)]
    base = PIBase(pi_gains(), spec.error_gain, plant.dt, 2, 3)
    for _ in range(300):
        want = np.stack([c.act(o) for c, o in zip(pis, obs, strict=True)])
        got = base.act(torch.from_numpy(local_observation(obs, 3))).numpy()
        np.testing.assert_allclose(got, want, atol=1e-5)
        obs = line.step(want).obs
    # a zero residual on the PI base, scored as a controller, is the PI
    view = Views(spec, 3, 0.05, 1e-4, central=False, anchored=True)
    up = PPOUpdate(_opts(critic="local"), [view], 1, lambda r: r, torch.Generator().manual_seed(0))
    with torch.no_grad():
        up.policy_mlp().weights[-1].zero_()
    save_policy(tmp_path / "p.npz", up.policy_mlp(), up.squash, view.local_tf, {"base": "pi", "pi": pi_gains()},
                spec.error_gain)
    ctrl, pi = MARLController(plant, spec, tmp_path / "p.npz"), build_controller(controller_yaml("pi"), plant, spec, "pi")
    obs = line.reset(np.random.default_rng(2))[:1]
    ctrl.reset()
    for _ in range(200):
        a = ctrl.act(obs[0])
        np.testing.assert_allclose(a, pi.act(obs[0]), atol=1e-6)
        obs = LineTask.step(line, np.stack([a, a])).obs[:1]
