"""Each learner default is stated once: in its options dataclass (r2r_toolkit/config/algos.py).

Change detectors: the composed ``algo`` nodes carry exactly the dataclasses' fields and values, the
conf/algo files hold names only (residual_sac: only what it changes over fast_sac), and the
training code's own dataclasses take their defaults from the same place.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from r2r_toolkit.config import ConfigError, compose, config_dir
from r2r_toolkit.config.algos import FastSACOptions, PPOOptions, SB3SACOptions

HEADER = {"_target_", "name", "label"}
LEARNERS = [("sac", SB3SACOptions), ("fast_sac", FastSACOptions), ("ppo", PPOOptions)]


def _defaults(options: type) -> dict:
    """The dataclass's fields and defaults, nested dataclasses as dicts (walked field by field)."""
    out = {}
    for f in dataclasses.fields(options):
        value = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out[f.name] = _defaults(type(value)) if dataclasses.is_dataclass(value) else value
    return out


def _algo(name: str, *overrides: str) -> dict:
    return OmegaConf.to_container(compose("train", [f"algo={name}", *overrides]).algo)


def _same(a, b) -> bool:
    """Equal values of equal types (True is not 1, 1 is not 1.0)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(_same, a, b))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("name,options", LEARNERS)
def test_the_composed_node_is_the_dataclass(name, options):
    """Every field of the options dataclass, with its value, and nothing else but the names."""
    node = _algo(name)
    assert set(node) - set(_defaults(options)) == HEADER
    body = {k: v for k, v in node.items() if k not in HEADER}
    assert _same(body, _defaults(options)), {k: (body.get(k), v) for k, v in _defaults(options).items()
                                             if not _same(body.get(k), v)}


@pytest.mark.parametrize("name", ["fast_sac", "ppo"])
def test_the_algo_file_names_its_learner_and_nothing_else(name):
    doc = yaml.safe_load((config_dir() / "algo" / f"{name}.yaml").read_text())
    assert set(doc) == HEADER | {"defaults"} and doc["defaults"] == [f"base_{name}", "_self_"]
    assert doc["name"] == name and doc["_target_"].startswith("r2r_toolkit.training.learners.")


def test_residual_sac_states_only_what_it_changes():
    """Each key of conf/algo/residual_sac.yaml changes fast_sac's value (no default restated), and the
    composed node is fast_sac's with exactly those keys changed."""
    doc = yaml.safe_load((config_dir() / "algo" / "residual_sac.yaml").read_text())
    assert doc.pop("defaults") == ["fast_sac", "_self_"]
    fast, residual = _algo("fast_sac"), _algo("residual_sac")
    restated = [k for k, v in doc.items() if _same(fast[k], residual[k]) or k not in fast]
    assert not restated, f"residual_sac.yaml restates (or adds) {restated}"
    assert list(residual) == list(fast)
    assert {k for k in fast if not _same(fast[k], residual[k])} == set(doc)


def test_the_training_dataclasses_take_their_defaults_from_the_options():
    from r2r_toolkit.training.fast_sac.sac import SACHyper
    from r2r_toolkit.training.fast_sac.trainer import LearnerAids, Schedule

    opt = _defaults(FastSACOptions)
    resolved = {"bf16", "anchor", "obs_transform", "base"}  # options run.py turns into another type (auto -> a bool, a name -> a base, ...)
    hp = SACHyper(obs_dim=22, act_dim=3)
    shared = [f.name for f in dataclasses.fields(SACHyper) if f.name in opt and f.name not in resolved]
    assert len(shared) == 17
    for name in shared:
        assert _same(getattr(hp, name), tuple(opt[name]) if name == "net_arch" else opt[name]), name
    assert hp.init_log_alpha == math.log(opt["init_ent_coef"])
    for cls, instance in ((Schedule, Schedule()), (LearnerAids, LearnerAids())):
        names = [f.name for f in dataclasses.fields(cls) if f.name in opt and f.name not in resolved]
        assert names and all(_same(getattr(instance, n), opt[n]) for n in names), cls


def test_the_paper_values_are_shared_by_sb3_and_the_fast_sac():
    from r2r_toolkit.config.algos import PaperSAC

    sac, fast = _algo("sac"), _algo("fast_sac")
    for f in dataclasses.fields(PaperSAC):
        assert _same(sac[f.name], fast[f.name]), f.name


@pytest.mark.parametrize("name,override,message", [
    ("fast_sac", "algo.learning_start=1", "algo.learning_start: unknown key"),
    ("residual_sac", "algo.obs_transform.tension=1", "algo.obs_transform.tension: unknown key"),
    ("ppo", "algo.actor.init_sd=0.1", "algo.actor.init_sd: unknown key"),
    ("ppo", "algo.algorithm.learning_rate=fast",
     "algo.algorithm.learning_rate='fast': must be a number (its default is 0.0001)"),
    ("residual_sac", "algo.learning_starts=x", "algo.learning_starts='x': must be an integer (its default is 5000)"),
])
def test_a_typo_or_a_wrong_type_fails_at_composition(name, override, message):
    with pytest.raises(ConfigError, match="^" + message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        compose("train", [f"algo={name}", override])


def test_a_resumed_fast_sac_run_saved_before_an_option_existed_takes_its_default():
    from r2r_toolkit.training.fast_sac.run import saved_with_defaults

    saved = compose("train", ["algo=fast_sac"])
    old = OmegaConf.create(OmegaConf.to_container(saved))
    for key in ("actor_polyak", "anchor", "eval_on", "selection_episodes", "obs_transform"):
        del old.algo[key]
    old.algo.warmup_std = 0.3  # a saved value wins
    full = saved_with_defaults(old)
    assert full.algo.anchor == "off" and full.algo.eval_on == "phase" and full.algo.actor_polyak is None
    assert full.algo.selection_episodes is None and full.algo.obs_transform.tension_error is None
    assert full.algo.warmup_std == 0.3 and full.seed == saved.seed


def test_a_resumed_ppo_run_saved_before_learn_std_learns_its_std(tmp_path):
    from r2r_toolkit.training.ppo.training import saved_config

    cfg = OmegaConf.to_container(compose("train", ["algo=ppo", "algo.num_envs=8"]))
    del cfg["algo"]["actor"]["learn_std"], cfg["algo"]["actor"]["min_std"], cfg["algo"]["lr_final"]
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    algo = saved_config(Path(tmp_path))["algo"]
    assert algo["actor"]["learn_std"] is True  # what such a run trained with (rsl-rl's std then)
    assert algo["actor"]["min_std"] is None and algo["lr_final"] is None and algo["num_envs"] == 8


def test_ppo_checkpoints_go_through_the_atomic_writer(tmp_path, monkeypatch):
    import torch

    from r2r_toolkit.config import plant_from_cfg, task_from_cfg, to_plain
    from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv
    from r2r_toolkit.training.ppo import rsl_rl_train_cfg, runner_class
    from r2r_toolkit.training.ppo import runner as runner_module

    written = []
    real = runner_module.atomic_write_bytes
    monkeypatch.setattr(runner_module, "atomic_write_bytes", lambda path, data: written.append(path) or real(path, data))
    c = to_plain(compose("train", ["algo=ppo", "algo.actor.hidden_dims=[8]", "algo.critic.hidden_dims=[8]"]))
    env = R2RVecEnv(num_envs=4, view="centralised", seed=0, plant=plant_from_cfg(c["plant"]), task=task_from_cfg(c["task"]))
    r = runner_class()(env, rsl_rl_train_cfg(c["algo"], 1, str(tmp_path / "c.csv")), log_dir=None)
    r.save(str(tmp_path / "model_0.pt"))
    assert written == [str(tmp_path / "model_0.pt")]
    assert "actor_state_dict" in torch.load(tmp_path / "model_0.pt", weights_only=True)
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_ppo_entry_composes_the_train_config():
    """``python -m r2r_toolkit.training.ppo``: the train config with algo=ppo (no defaults of its own)."""
    from r2r_toolkit.training.ppo import main

    assert main(["algo.num_envs=0"]) == 2
    assert main(["algo.nope=1"]) == 2
