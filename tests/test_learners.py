"""One learner interface: train, resume, ablate, scoring and report reach a learner only through
its :class:`~r2r_toolkit.training.learners.Learner` (no dispatch on its name)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from r2r_toolkit.config import compose
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.training import learners
from r2r_toolkit.training.learners import learner_for

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------- every conf/algo entry
@pytest.mark.parametrize("algo,name,controller,curve,lockstep,steps", [
    ("sac", "SB3SAC", "sac", "learning_curve.csv", False, 500_000),
    ("fast_sac", "FastSAC", "sac", "curve.csv", True, 500_000),
    ("residual_sac", "FastSAC", "sac", "curve.csv", True, 100_000),
    ("ppo", "RslRlPPO", "ppo", "eval_curve.csv", False, 30 * 128 * 512),
])
def test_each_algo_entry_names_its_learner_and_what_it_owns(algo, name, controller, curve, lockstep, steps, tmp_path):
    cfg = compose("train", [f"algo={algo}"])
    learner = learner_for(cfg.algo)
    assert learner is getattr(learners, name)
    assert (learner.controller, learner.curve_file, learner.lockstep) == (controller, curve, lockstep)
    assert learner.total_timesteps(cfg.algo) == steps
    assert learner.resume_point(tmp_path) is None  # nothing to resume in an empty folder
    learner.validate(cfg)
    assert not learner.in_one_process(cfg.algo)  # algo.lockstep=auto: one run per process on a CPU
    if lockstep:
        assert learner.in_one_process(OmegaConf.merge(cfg.algo, {"lockstep": "true"}))


def test_the_learner_scores_a_run_with_its_controller_and_best_or_last_model(tmp_path):
    from r2r_toolkit.training.learners import SB3SAC, FastSAC, RslRlPPO

    sb3, ppo, lock = tmp_path / "sb3", tmp_path / "ppo", tmp_path / "lock"
    for d, files in ((sb3, ["best_model.zip", "last_model.zip"]), (ppo, ["policy.pt", "policy_last.pt"]),
                     (lock / "three_phase_s7", ["best_actor.npz", "last_actor.npz"])):
        d.mkdir(parents=True)
        for f in files:
            (d / f).write_bytes(b"")
    assert SB3SAC.evaluation(sb3) == ("sac", sb3 / "best_model.zip")
    assert SB3SAC.evaluation(sb3, "last") == ("sac", sb3 / "last_model.zip")
    assert RslRlPPO.evaluation(ppo) == ("ppo", ppo / "policy.pt")
    assert RslRlPPO.evaluation(ppo, "last") == ("ppo", ppo / "policy_last.pt")
    # a lockstep run dir of one member: that member's model
    assert FastSAC.evaluation(lock) == ("sac", lock / "three_phase_s7" / "best_actor.npz")
    assert FastSAC.evaluation(lock / "three_phase_s7", "last")[1].name == "last_actor.npz"
    (sb3 / "best_model.zip").unlink()  # no best model: best is the last
    assert SB3SAC.evaluation(sb3)[1].name == "last_model.zip"
    for learner, run in ((SB3SAC, sb3), (RslRlPPO, ppo), (FastSAC, lock)):
        with pytest.raises(ConfigError, match=r"^controller.model='worst': must be best or last$"):
            learner.evaluation(run, "worst")


def test_ablate_plans_ppo_members_as_one_run_per_job():
    from r2r_cli.ablate_cmd import ablation_plan

    plan = ablation_plan(["algo=ppo", "algo.max_iterations=2", "algo.num_envs=64", "seed=1"])
    assert list(plan.variants) == ["three_phase", "domain_randomization", "vanilla"] and plan.seeds == [1]
    assert all(j.multirun and not j.fast for j in plan.jobs)
    assert all("algo=ppo" in j.overrides and "seed=1" in j.overrides for j in plan.jobs)


# ---------------------------------------------------------------------------- a new learner: one module
NEW_LEARNER = '''
    """A learner made in a test: a module and a _target_, nothing else."""
    import json
    from pathlib import Path

    from omegaconf import OmegaConf

    from r2r_toolkit.errors import ConfigError
    from r2r_toolkit.training.learners import Learner

    def validate(cfg):
        if cfg.algo.get("bad"):
            raise ConfigError(f"algo.bad={cfg.algo.bad}: must be false")

    def train(cfg, run_dir):
        out = Path(str(cfg.get("resume") or run_dir))
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
        (out / "my_curve.csv").write_text("steps,reward\\n10,-2.0\\n20,-1.0\\n")
        (out / "summary.json").write_text(json.dumps({"resumed": bool(cfg.get("resume"))}))
        return {"run_dir": str(out)}

    def resume_point(run_dir):
        p = Path(run_dir) / "ckpt.txt"
        return p if p.is_file() else None

    def model_file(run_dir, model):
        return Path(run_dir) / f"{model}.txt"

    def steps(algo):
        return 20

    Mine = Learner("my_learner:validate", "my_learner:train", resume_fn="my_learner:resume_point",
                   model_fn="my_learner:model_file", controller="lqr", curve_file="my_curve.csv",
                   curve_columns=(("steps", "timesteps"), ("reward", "eval_mean_reward")),
                   steps_fn="my_learner:steps", scores_in_train=False)
'''


def test_a_new_learner_is_one_module_and_a_target(tmp_path, monkeypatch):
    """train, resume check, final scores and the report reach a learner no code names."""
    from r2r_cli.train_cmd import check_resume_dir

    from r2r_toolkit.reporting import discover

    (tmp_path / "my_learner.py").write_text(textwrap.dedent(NEW_LEARNER))
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = compose("train", ["final_eval.cases=[nominal]", "final_eval.n_episodes=1", "seed=3"])
    OmegaConf.set_struct(cfg, False)
    cfg.algo = OmegaConf.create({"_target_": "my_learner.Mine", "name": "mine", "label": "mine"})
    learner = learner_for(cfg.algo)
    learner.validate(cfg)
    with pytest.raises(ConfigError, match="algo.bad=True"):
        learner.validate(OmegaConf.merge(cfg, {"algo": {"bad": True}}))
    run = tmp_path / "runs" / "mine_s3"
    summary = learner.train(cfg, str(run))
    # scored after training (scores_in_train=False) by its controller (lqr here) on the final_eval cases
    scores = json.loads((run / "final_scores.json").read_text())
    assert set(summary["final_scores"]) == set(scores) == {"nominal"}
    assert scores["nominal"]["model"] == str(run / "best.txt")
    assert np.isfinite(scores["nominal"]["summary"]["tension_mae"]["mean"])
    with pytest.raises(ConfigError, match="no complete checkpoint"):
        check_resume_dir(run)
    (run / "ckpt.txt").write_text("")
    check_resume_dir(run)
    (tr,) = discover([tmp_path / "runs"])[0]
    assert (tr.learner, tr.total_timesteps, tr.seed) == ("mine", 20, 3)
    assert list(tr.curve["timesteps"]) == [10, 20] and list(tr.curve["eval_mean_reward"]) == [-2.0, -1.0]
    assert tr.scores["nominal"]["tension_mae"]["mean"] == scores["nominal"]["summary"]["tension_mae"]["mean"]
    with pytest.raises(ConfigError, match="algo._target_='my_learner.validate': not a learner"):
        learner_for({"_target_": "my_learner.validate"})


# ---------------------------------------------------------------------------- tiny fast SAC runs
TINY_FAST = ["algo.total_timesteps=400", "algo.learning_starts=100", "algo.net_arch=[16,16]", "algo.batch_size=32",
             "algo.buffer_size=1000", "algo.bf16=false", "eval.freq=200", "eval.n_episodes=1", "eval.baselines=false",
             "checkpoint.freq=200", "final_eval.cases=[nominal]", "final_eval.n_episodes=1", "progress_bar=false",
             "verbose=0", "torch_threads=1"]


@pytest.fixture(scope="module")
def fast_runs(tmp_path_factory):
    """A residual_sac run of one seed (scored) and a fast_sac lockstep run of two (not scored)."""
    import torch

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("fast")
    one = compose("train", ["algo=residual_sac", "seed=7", *TINY_FAST])
    learner_for(one.algo).train(one, str(root / "one"))
    two = compose("train", ["algo=fast_sac", "algo.seeds=[1,2]", *TINY_FAST, "final_eval.enabled=false"])
    learner_for(two.algo).train(two, str(root / "two"))
    return root


def _sac_controller(checkpoint, *extra):
    from r2r_toolkit.config import plant_from_cfg, task_from_cfg
    from r2r_toolkit.controllers.factory import build_controller

    cfg = compose("eval", ["controller=sac", f"checkpoint={checkpoint}", "case.n_episodes=1", *extra])
    return build_controller(cfg.controller, plant_from_cfg(cfg.plant), task_from_cfg(cfg.task), "sac"), cfg


def test_controller_sac_scores_a_fast_and_residual_sac_run_dir(fast_runs):
    from r2r_toolkit.evaluation import evaluate

    one = fast_runs / "one"
    best, cfg = _sac_controller(one)
    last, _ = _sac_controller(one, "controller.model=last")
    assert best.path == one / "three_phase_s7" / "best_actor.npz"
    assert last.path == one / "three_phase_s7" / "last_actor.npz"
    ev = evaluate(cfg, names=["sac"])
    assert np.isfinite(ev.summary["sac"]["tension_mae"]["mean"])
    # the run's own final scores went through the same learner: its best actor, on the cases asked
    scores = json.loads((one / "three_phase_s7" / "final_scores.json").read_text())
    assert set(scores) == {"nominal"} and scores["nominal"]["model"].endswith("three_phase_s7/best_actor.npz")
    # best and last model and the baselines, all scored in the same evaluation (the same episodes)
    nominal = scores["nominal"]
    assert nominal["models"]["last"]["model"].endswith("three_phase_s7/last_actor.npz")
    assert set(nominal["baselines"]) == {"lqr", "mpc"}
    assert nominal["summary"] == nominal["models"]["best"]["summary"]
    check = json.loads((one / "three_phase_s7" / "curve_check.json").read_text())
    assert set(check) == {"reached_at", "worst_after", "floor_at_worst", "holds"}
    # a member folder of the lockstep run scores directly; the lockstep run dir names its members
    member, _ = _sac_controller(fast_runs / "two" / "three_phase_s2", "controller.model=last")
    assert member.path.name == "last_actor.npz"
    with pytest.raises(ConfigError) as err:
        _sac_controller(fast_runs / "two")
    msg = str(err.value)
    assert "\n" not in msg and "a lockstep run of 2 members" in msg
    assert str(fast_runs / "two" / "three_phase_s1") in msg and str(fast_runs / "two" / "three_phase_s2") in msg


def test_last_and_best_model_scores_through_the_learner(fast_runs):
    from r2r_toolkit.training.learners import FastSAC

    run = fast_runs / "two" / "three_phase_s1"
    cfg = OmegaConf.load(run / "config.yaml")
    res = {m: FastSAC.score(run, cfg, ["nominal"], 1, model=m)["nominal"] for m in ("best", "last")}
    assert res["best"]["model"].endswith("best_actor.npz") and res["last"]["model"].endswith("last_actor.npz")
    assert all(np.isfinite(r["summary"]["tension_mae"]["mean"]) for r in res.values())


def test_resume_and_report_go_through_the_saved_runs_learner(fast_runs, tmp_path):
    from r2r_cli.train_cmd import check_resume_dir

    from r2r_toolkit.reporting import discover

    check_resume_dir(fast_runs / "one")  # its checkpoint read by FastSAC.resume_point
    (tmp_path / "config.yaml").write_text((fast_runs / "one" / "config.yaml").read_text())
    with pytest.raises(ConfigError, match=r"^resume=.*: no complete checkpoint in"):
        check_resume_dir(tmp_path)
    runs, _ = discover([fast_runs])  # the members, not the lockstep folders
    assert sorted((r.path.name, r.learner) for r in runs) == [
        ("three_phase_s1", "fast_sac"), ("three_phase_s2", "fast_sac"), ("three_phase_s7", "residual_sac")]
    assert all(r.total_timesteps == 400 and list(r.curve["timesteps"]) == [200, 400] for r in runs)


# ---------------------------------------------------------------------------- r2r ablate algo=ppo
@pytest.mark.slow
def test_ablate_ppo_trains_scores_and_tables_its_members(tmp_path):
    sweep = tmp_path / "ppo"
    args = [sys.executable, "-m", "r2r_cli.main", "ablate", "algo=ppo", "algo.max_iterations=2", "algo.num_envs=64",
            "algo.eval_episodes=2", "seed=1", "only=[vanilla]", "final_eval.n_episodes=2", f"ablate_dir={sweep}"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    scores = json.loads((sweep / "vanilla_s1" / "final_scores.json").read_text())
    assert set(scores) == {"nominal", "step"} and scores["step"]["model"].endswith("vanilla_s1/policy.pt")
    assert "vanilla (1 seed)" in (sweep / "ablation_curriculum.md").read_text()
    assert "Vanilla, ppo (ours, 1 seed)" in (sweep / "table4_ablation.md").read_text()
    again = subprocess.run(args, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert again.returncode == 0 and "[skip] vanilla seed 1: finished" in again.stdout
