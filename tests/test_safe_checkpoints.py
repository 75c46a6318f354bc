"""Crafted checkpoints run no code: every loader refuses a pickle payload or ignores it.

Each payload is a pickle whose ``__reduce__`` calls ``open(marker, "w")``: unpickling it creates
the marker file, so "the marker does not exist" means the payload never ran.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from r2r_toolkit.training.safe_state import CheckpointError, dumps_state, inside, load_state


class Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _sb3_zip(path: Path) -> Path:
    from stable_baselines3 import SAC

    from r2r_toolkit.controllers.networks import policy_kwargs
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    torch.manual_seed(0)
    model = SAC("MlpPolicy", CentralisedR2REnv(), policy_kwargs=policy_kwargs([8, 8]), buffer_size=100,
                learning_starts=10, seed=0, device="cpu")
    model.save(path)
    return path


def _rewrite_zip(src: Path, dst: Path, replace: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            zout.writestr(name, replace.get(name, zin.read(name)))
    return dst


@pytest.fixture(scope="module")
def sb3_zip(tmp_path_factory) -> Path:
    return _sb3_zip(tmp_path_factory.mktemp("sb3") / "model.zip")


# ------------------------------------------------------------------ state trees
def test_state_round_trip_keeps_types_and_bits(tmp_path):
    g = np.random.default_rng(3)
    g.standard_normal(5)
    tree = {"t": 3, 1: (1.5, None, True), "arr": np.arange(4.0), "x": np.float32(2.5), "inf": float("inf"),
            "tensor": torch.randn(3, dtype=torch.float64), "bf": torch.ones(2, dtype=torch.bfloat16),
            "rng": g, "py": ("a", [1, 2])}
    p = tmp_path / "s.npz"
    p.write_bytes(dumps_state(tree))
    back = load_state(p)
    assert back["t"] == 3 and back[1] == (1.5, None, True) and back["py"] == ("a", [1, 2])
    assert back["inf"] == float("inf") and isinstance(back["x"], np.float32)
    np.testing.assert_array_equal(back["arr"], tree["arr"])
    assert torch.equal(back["tensor"], tree["tensor"]) and back["bf"].dtype == torch.bfloat16
    assert back["rng"].standard_normal() == g.standard_normal()


def test_state_refuses_objects_it_cannot_store(tmp_path):
    with pytest.raises(TypeError, match="cannot save a Payload"):
        dumps_state({"x": Payload(tmp_path / "m")})


def test_state_with_a_pickled_object_array_is_refused(tmp_path):
    marker = tmp_path / "marker"
    arr = np.empty(1, dtype=object)
    arr[0] = Payload(marker)
    np.savez(tmp_path / "s.npz", __tree__=np.asarray(json.dumps({"format": "r2r-state-1", "tree": {"a": 0}})),
             a0=arr)
    with pytest.raises(CheckpointError, match="unreadable"):
        load_state(tmp_path / "s.npz")
    assert not marker.exists()


@pytest.mark.parametrize("content", [b"", b"garbage", b"PK\x03\x04truncated"])
def test_state_file_not_npz_is_one_line(tmp_path, content):
    (tmp_path / "s.npz").write_bytes(content)
    with pytest.raises(CheckpointError, match="state file") as err:
        load_state(tmp_path / "s.npz")
    assert "\n" not in str(err.value)


def test_inside_refuses_paths_that_leave_the_root(tmp_path):
    (tmp_path / "run").mkdir()
    assert inside(tmp_path / "run", "a/b") == (tmp_path / "run" / "a" / "b").resolve()
    for bad in ("../x", "/etc/passwd", "a/../../x", "", None, 3):
        with pytest.raises(CheckpointError):
            inside(tmp_path / "run", bad)
    (tmp_path / "run" / "link").symlink_to(tmp_path)
    with pytest.raises(CheckpointError, match="outside"):
        inside(tmp_path / "run", "link/x")


# ------------------------------------------------------------------ SB3 training checkpoints
def test_sb3_checkpoint_state_pkl_is_never_unpickled(tmp_path):
    from r2r_toolkit.training.checkpoint import latest_checkpoint

    marker = tmp_path / "marker"
    folder = tmp_path / "checkpoints" / "step_000000100"
    folder.mkdir(parents=True)
    (folder / "state.pkl").write_bytes(pickle.dumps(Payload(marker)))
    (tmp_path / "checkpoints" / "latest.json").write_text(json.dumps({"timesteps": 100, "path": folder.name}))
    with pytest.raises(CheckpointError, match="pickled state.pkl"):
        latest_checkpoint(tmp_path)
    assert not marker.exists()


@pytest.mark.parametrize("latest", ['{"path": "../../outside"}', '{"path": "/tmp"}', "{not json", "[1]",
                                    '{"timesteps": 1}'])
def test_sb3_latest_json_bad_or_outside_is_refused(tmp_path, latest):
    from r2r_toolkit.training.checkpoint import latest_checkpoint

    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "latest.json").write_text(latest)
    with pytest.raises(CheckpointError):
        latest_checkpoint(tmp_path)


# ------------------------------------------------------------------ SB3 zips for eval / export
def test_sb3_zip_pickled_data_fields_are_ignored(sb3_zip, tmp_path):
    from stable_baselines3 import SAC

    from r2r_toolkit.controllers.sb3_weights import load_policy

    marker = tmp_path / "marker"
    with zipfile.ZipFile(sb3_zip) as z:
        data = json.loads(z.read("data"))
    blob = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    for key in ("observation_space", "action_space", "policy_kwargs", "lr_schedule", "policy_class"):
        data[key][":serialized:"] = blob
    crafted = _rewrite_zip(sb3_zip, tmp_path / "crafted.zip", {"data": json.dumps(data).encode()})
    policy = load_policy(crafted)
    assert not marker.exists()
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 22)).astype(np.float32)
    ref = SAC.load(sb3_zip, device="cpu").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], ref)


def test_sb3_zip_pickle_in_policy_pth_is_refused(sb3_zip, tmp_path):
    from r2r_toolkit.controllers.sb3_weights import load_policy

    marker = tmp_path / "marker"
    buf = io.BytesIO()
    torch.save({"actor.mu.weight": Payload(marker)}, buf)
    crafted = _rewrite_zip(sb3_zip, tmp_path / "crafted.zip", {"policy.pth": buf.getvalue()})
    with pytest.raises(CheckpointError, match="not a plain weights file"):
        load_policy(crafted)
    assert not marker.exists()


def test_eval_controller_and_export_load_a_crafted_zip_safely(sb3_zip, tmp_path):
    from r2r_toolkit.controllers.learned import SB3PolicyController
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import TaskSpec
    from r2r_toolkit.training.export import export_policy

    marker = tmp_path / "marker"
    with zipfile.ZipFile(sb3_zip) as z:
        data = json.loads(z.read("data"))
    data["action_space"][":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    crafted = _rewrite_zip(sb3_zip, tmp_path / "crafted.zip", {"data": json.dumps(data).encode()})
    ctrl = SB3PolicyController(PlantParams(), TaskSpec(), checkpoint=crafted)
    assert ctrl.act(np.zeros(22)).shape == (3,)
    rep = export_policy(crafted, out_dir=tmp_path / "export", onnx=False, n_verify=8)
    assert rep["numpy"]["max_abs_diff"] < 1e-5
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["random", "truncated", "no_policy", "data_not_json", "wrong_arch"])
def test_sb3_zip_broken_is_one_line(sb3_zip, tmp_path, kind):
    from r2r_toolkit.controllers.sb3_weights import load_policy

    p = tmp_path / "bad.zip"
    raw = sb3_zip.read_bytes()
    if kind == "random":
        p.write_bytes(np.random.default_rng(0).bytes(4096))
    elif kind == "truncated":
        p.write_bytes(raw[: len(raw) // 2])
    elif kind == "no_policy":
        with zipfile.ZipFile(sb3_zip) as zin, zipfile.ZipFile(p, "w") as zout:
            zout.writestr("data", zin.read("data"))
    elif kind == "data_not_json":
        _rewrite_zip(sb3_zip, p, {"data": b"\x80\x04not json"})
    else:
        with zipfile.ZipFile(sb3_zip) as z:
            data = json.loads(z.read("data"))
        data["policy_kwargs"]["net_arch"] = {"pi": [16], "qf": [16]}
        _rewrite_zip(sb3_zip, p, {"data": json.dumps(data).encode()})
    with pytest.raises(CheckpointError) as err:
        load_policy(p)
    assert "\n" not in str(err.value) and str(p) in str(err.value)


# ------------------------------------------------------------------ fast SAC and PPO
def _fast_trainer(out: Path):
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    cur = Curriculum("one", (Phase(1.0, ReferenceDistribution()),))
    return FastSACTrainer([RunSpec(0, cur)], PlantParams(), TaskSpec(),
                          schedule=Schedule(total_timesteps=100, n_eval_episodes=1), out_dir=out, verbose=0,
                          net_arch=(8, 8))


def test_fast_sac_resume_refuses_payloads_and_escapes(tmp_path):
    marker = tmp_path / "marker"
    tr = _fast_trainer(tmp_path / "run")
    root = tmp_path / "run" / "checkpoints"
    (root / "step_10").mkdir(parents=True)
    buf = io.BytesIO()
    torch.save({"t": Payload(marker)}, buf)
    (root / "step_10" / "state.pt").write_bytes(buf.getvalue())  # the old format: not read
    (root / "step_10" / "state.npz").write_bytes(buf.getvalue())
    (root / "latest.json").write_text('{"step": 10, "folder": "step_10"}')
    with pytest.raises(CheckpointError):
        tr.resume()
    (root / "latest.json").write_text('{"step": 10, "folder": "../../.."}')
    with pytest.raises(CheckpointError, match="outside"):
        tr.resume()
    (root / "latest.json").write_text("{broken")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        tr.resume()
    assert not marker.exists()


def test_ppo_checkpoint_loader_is_weights_only(tmp_path):
    from r2r_toolkit.training.ppo import PPOConfigError, load_weights_only

    marker = tmp_path / "marker"
    torch.save({"iter": 3, "infos": {"r2r": Payload(marker)}}, tmp_path / "model_3.pt")
    with pytest.raises(PPOConfigError, match="not a plain weights file"):
        load_weights_only(tmp_path / "model_3.pt")
    assert not marker.exists()
    torch.save({"iter": 3, "actor_state_dict": {"w": torch.ones(2)}}, tmp_path / "ok.pt")
    assert load_weights_only(tmp_path / "ok.pt")["iter"] == 3


# ------------------------------------------------------------------ PPO eval (policy.pt)
def _ppo_export(folder: Path, fmt: str, weights: bytes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    meta = {"view": "centralised", "n_sections": 3, "obs_dim": 15, "format": fmt, "normaliser": None,
            "layers": [{"type": "linear", "in": 15, "out": 3}]}
    (folder / "policy.json").write_text(json.dumps(meta))
    (folder / "policy.pt").write_bytes(weights)
    return folder


@pytest.mark.parametrize("fmt", ["state_dict", "torchscript"])
@pytest.mark.parametrize("how", ["torch_save", "plain_pickle"])
def test_ppo_eval_never_unpickles_a_crafted_policy(tmp_path, fmt, how):
    """`r2r eval controller=ppo` reads policy.pt weights-only; an old TorchScript export is refused unread."""
    from r2r_toolkit.controllers.ppo_policy import PPOConfigError, PPOPolicyController
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import TaskSpec

    marker = tmp_path / "marker"
    if how == "torch_save":
        buf = io.BytesIO()
        torch.save({"mlp.0.weight": Payload(marker), "mlp.0.bias": torch.zeros(3)}, buf)
        blob = buf.getvalue()
    else:
        blob = pickle.dumps(Payload(marker))
    run = _ppo_export(tmp_path / "run", fmt, blob)
    with pytest.raises(PPOConfigError) as err:
        PPOPolicyController(PlantParams(), TaskSpec(), run)
    assert not marker.exists()
    assert len(str(err.value).splitlines()) == 1
    if fmt == "torchscript":
        assert "old policy format" in str(err.value)


def test_ppo_eval_cli_refuses_a_crafted_policy_in_one_line(tmp_path):
    import os
    import subprocess
    import sys

    marker = tmp_path / "marker"
    run = _ppo_export(tmp_path / "run", "state_dict", pickle.dumps(Payload(marker)))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("R2R_DEBUG", None)
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "eval", "case=nominal", "controller=ppo",
                          f"checkpoint={run}", "case.n_episodes=1", "task.max_steps=20", "figures=false",
                          f"hydra.run.dir={tmp_path / 'ev'}"], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2 and "policy.pt" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not marker.exists()
