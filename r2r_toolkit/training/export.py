"""Export a trained SAC policy's deterministic actor: ONNX and plain numpy weights.

The deterministic action of an SB3 SAC actor is ``tanh(mu(latent_pi(obs)))`` (the mean of the
squashed Gaussian); both exports compute exactly that and are checked against SB3's
``predict(obs, deterministic=True)`` on a batch of observations before they are reported.
The policy is rebuilt from the zip's weights alone (``policy.pth`` read with
``torch.load(weights_only=True)``; see :mod:`r2r_toolkit.controllers.sb3_weights`), so exporting
a zip from elsewhere runs none of its code. ``onnx``/``onnxruntime`` are optional (the ``export`` extra): without them only the ``.npz``
is written.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from r2r_toolkit.controllers.numpy_actor import NumpyActor
from r2r_toolkit.training.checkpoint import atomic_write_bytes, atomic_write_json

NUMPY_ACTIVATIONS = ("ELU", "ReLU", "Tanh")


def load_sac(checkpoint: Union[str, Path], device: str = "cpu"):
    """The SB3 SAC policy of a run dir (best model, else last) or a ``.zip``, from its weights only.

    Nothing in the zip is unpickled (:mod:`r2r_toolkit.controllers.sb3_weights`).
    """
    from r2r_toolkit.controllers.learned import SB3_MODELS, resolve_checkpoint
    from r2r_toolkit.controllers.sb3_weights import load_policy

    return load_policy(resolve_checkpoint(checkpoint, layouts=(SB3_MODELS,)), device=device)


def torch_actor(model):
    """A ``torch.nn.Module`` mapping observations (B, 7N+1) to deterministic actions (B, N)."""
    import torch
    from torch import nn

    actor = model.actor

    class DeterministicActor(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.latent_pi = actor.latent_pi
            self.mu = actor.mu

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return torch.tanh(self.mu(self.latent_pi(torch.flatten(obs, 1))))

    return DeterministicActor().eval()


def numpy_weights(model) -> dict[str, np.ndarray]:
    """Arrays ``W0, b0, ..., Wk, bk`` (W as (in, out), float32) and the hidden activation name."""
    from torch import nn

    actor = model.actor
    layers = [m for m in actor.latent_pi.modules() if isinstance(m, nn.Linear)] + [actor.mu]
    acts = {type(m).__name__ for m in actor.latent_pi.modules() if not isinstance(m, (nn.Linear, nn.Sequential))}
    if len(acts) != 1 or next(iter(acts)) not in NUMPY_ACTIVATIONS:
        raise ValueError(f"actor activations {sorted(acts)}: numpy export supports one of {NUMPY_ACTIVATIONS}")
    out: dict[str, np.ndarray] = {"activation": np.asarray(next(iter(acts)))}
    for i, lin in enumerate(layers):
        out[f"W{i}"] = lin.weight.detach().cpu().numpy().T.astype(np.float32)
        out[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    out["n_layers"] = np.asarray(len(layers))
    return out


def onnx_available() -> bool:
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def export_onnx(model, path: Union[str, Path]) -> Path:
    """Write the deterministic actor as ONNX (input ``obs`` (batch, 7N+1), output ``action``)."""
    import torch

    module = torch_actor(model)
    dummy = torch.zeros((1,) + tuple(model.observation_space.shape), dtype=torch.float32)
    buf = io.BytesIO()
    torch.onnx.export(module, (dummy,), buf, input_names=["obs"], output_names=["action"],
                      dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, opset_version=17,
                      dynamo=False)
    return atomic_write_bytes(path, buf.getvalue())


def onnx_session(path: Union[str, Path]):
    """An onnxruntime CPU session of an exported actor (one intra-op thread)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])


def verification_observations(model, n: int, seed: int) -> np.ndarray:
    """``n`` observations: half from rollouts of the policy on the nominal env, half uniform in [-1, 1]."""
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    rng = np.random.default_rng(seed)
    dim = int(model.observation_space.shape[0])
    n_sec = (dim - 1) // 7
    env = CentralisedR2REnv(n_sections=n_sec)
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(n - n // 2):
        rows.append(obs)
        a, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            obs, _ = env.reset()
    rows += list(rng.uniform(-1, 1, size=(n // 2, dim)).astype(np.float32))
    return np.asarray(rows, dtype=np.float32)


def export_policy(checkpoint: Union[str, Path, None], out_dir: Optional[Union[str, Path]] = None,
                  onnx: bool = True, n_verify: int = 256, atol: float = 1e-5, seed: int = 0) -> dict[str, Any]:
    """Export and verify; write ``actor.npz``, ``actor.onnx`` and ``export.json`` into ``out_dir``.

    Raises
    ------
    ValueError
        An export disagrees with SB3's deterministic predict by more than ``atol``.
    """
    import math

    import torch

    from r2r_toolkit.controllers.learned import SB3_MODELS, resolve_checkpoint
    from r2r_toolkit.errors import ConfigError

    if isinstance(n_verify, bool) or not isinstance(n_verify, int) or n_verify < 1:
        raise ConfigError(f"n_verify={n_verify!r}: must be an integer >= 1 (observations to verify on)")
    if isinstance(atol, bool) or not isinstance(atol, (int, float)) or not math.isfinite(atol) or atol < 0:
        raise ConfigError(f"atol={atol!r}: must be a finite number >= 0")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed={seed!r}: must be an integer >= 0")
    src = resolve_checkpoint(checkpoint, layouts=(SB3_MODELS,))
    model = load_sac(src)
    out = Path(out_dir) if out_dir else (src.parent / "export")
    out.mkdir(parents=True, exist_ok=True)
    obs = verification_observations(model, int(n_verify), int(seed))
    ref, _ = model.predict(obs, deterministic=True)
    report: dict[str, Any] = {"source": str(src), "n_verify": int(len(obs)), "atol": float(atol),
                              "obs_dim": int(obs.shape[1]), "act_dim": int(ref.shape[1]),
                              "actor_parameters": int(sum(p.numel() for p in torch_actor(model).parameters()))}

    weights = numpy_weights(model)
    bio = io.BytesIO()
    np.savez(bio, **weights)
    atomic_write_bytes(out / "actor.npz", bio.getvalue())
    np_act = NumpyActor.load(out / "actor.npz")(obs)
    report["numpy"] = {"path": str(out / "actor.npz"), "max_abs_diff": float(np.max(np.abs(np_act - ref)))}
    with torch.no_grad():
        t_act = torch_actor(model)(torch.as_tensor(obs)).numpy()
    report["torch"] = {"max_abs_diff": float(np.max(np.abs(t_act - ref)))}
    if onnx and onnx_available():
        path = export_onnx(model, out / "actor.onnx")
        o_act = onnx_session(path).run(None, {"obs": obs})[0]
        report["onnx"] = {"path": str(path), "max_abs_diff": float(np.max(np.abs(o_act - ref)))}
    elif onnx:
        report["onnx"] = {"skipped": "onnx/onnxruntime not installed (pip install 'r2r-toolkit[export]')"}
    report["time"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    atomic_write_json(out / "export.json", report)
    for key in ("numpy", "torch", "onnx"):
        diff = report.get(key, {}).get("max_abs_diff")
        if diff is not None and diff > atol:
            raise ConfigError(f"export {key}: max |action - SB3 predict| = {diff:.3g} > atol={atol}")
    line = ", ".join(f"{k} max |diff| {report[k]['max_abs_diff']:.2e}" for k in ("numpy", "torch", "onnx")
                     if "max_abs_diff" in report.get(k, {}))
    print(f"exported {src} -> {out} (actor.npz" + (", actor.onnx" if "path" in report.get("onnx", {}) else "")
          + f"); verified on {len(obs)} observations against SB3 predict(deterministic=True): {line}")
    return report
