"""Export of a multi-agent run's per-roller policy: the plain ``.npz`` (numpy) and ONNX, both
verified against the policy the controller runs.

The ONNX graph takes ``local`` (batch, rollers, 12): one row of 12 local features per roller,
any number of rollers for a shared policy; it returns ``action`` (batch, rollers), the
normalised residual torques. So a drive computes its own action from its own measurements.
"""

from __future__ import annotations

import io
import shutil
import time
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
import torch

from r2r_toolkit.controllers.marl import PerRollerPolicy, anchor_matrix, model_file
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.training.checkpoint import atomic_write_bytes, atomic_write_json

PathLike = Union[str, Path]


class TorchPerRoller(torch.nn.Module):
    """:class:`~r2r_toolkit.controllers.marl.PerRollerPolicy` as a torch module (for ONNX)."""

    def __init__(self, policy: PerRollerPolicy) -> None:
        super().__init__()
        self.groups, self.squash, self.activation = policy.groups, policy.squash, policy.activation
        self.anchored = policy.anchor_gain is not None
        if self.anchored:
            self.register_buffer("anchor", torch.from_numpy(anchor_matrix(policy.anchor_gain)))
        self.weights = torch.nn.ParameterList([torch.nn.Parameter(torch.from_numpy(w), requires_grad=False)
                                               for w, _ in policy.layers])
        self.biases = torch.nn.ParameterList([torch.nn.Parameter(torch.from_numpy(b), requires_grad=False)
                                              for _, b in policy.layers])
        tf = policy.transform
        self.register_buffer("scale", torch.from_numpy(tf.scale if tf is not None else np.ones(12, np.float32)))
        self.register_buffer("mask", torch.from_numpy(tf.mask if tf is not None else np.zeros(12, bool)))

    def _head(self, x: torch.Tensor) -> torch.Tensor:
        x = x * self.scale
        x = torch.where(self.mask, x.sign() * x.abs().log1p(), x)
        act = {"tanh": torch.tanh, "elu": torch.nn.functional.elu, "relu": torch.relu}[self.activation]
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w[0] + b[0] if self.groups == 1 else torch.einsum("bni,nio->bno", x, w) + b
            if i < n - 1:
                x = act(x)
        return x[..., 0]

    def forward(self, local: torch.Tensor) -> torch.Tensor:
        a = self._head(local)
        if self.anchored:
            a = a - self._head(local @ self.anchor)
        return torch.tanh(a) if self.squash == "tanh" else a.clamp(-1.0, 1.0)


def verification_locals(policy: PerRollerPolicy, n: int, seed: int) -> np.ndarray:
    """(n, rollers, 12) local observations to verify an export on: small errors near the reference
    (where the policy acts finely) and wide ones."""
    rollers = policy.groups if policy.groups > 1 else 3
    rng = np.random.default_rng(seed)
    near = rng.normal(0.0, 1e-3, (n // 2, rollers, 12))
    wide = rng.uniform(-1.0, 1.0, (n - n // 2, rollers, 12))
    return np.concatenate([near, wide]).astype(np.float32)


def export_marl_policy(checkpoint: Optional[PathLike], out_dir: Optional[PathLike] = None, onnx: bool = True,
                       n_verify: int = 256, atol: float = 1e-5, seed: int = 0, model: str = "best") -> dict[str, Any]:
    """Write ``policy.npz``, ``policy.onnx`` and ``export.json`` into ``out_dir``, each verified.

    Raises
    ------
    ConfigError
        An export disagrees with the numpy policy by more than ``atol``.
    """
    from r2r_toolkit.training.export import onnx_available, onnx_session

    src = model_file(checkpoint, model, field="model")
    policy = PerRollerPolicy(src)
    out = Path(out_dir) if out_dir else src.parent / "export"
    out.mkdir(parents=True, exist_ok=True)
    if out.resolve() != src.parent.resolve() or src.name != "policy.npz":
        tmp = out / "policy.npz.tmp"
        shutil.copyfile(src, tmp)
        tmp.replace(out / "policy.npz")
    local = verification_locals(policy, int(n_verify), int(seed))
    ref = policy(local)
    module = TorchPerRoller(policy).eval()
    with torch.no_grad():
        t_act = module(torch.from_numpy(local)).numpy()
    report: dict[str, Any] = {"source": str(src), "n_verify": int(len(local)), "atol": float(atol),
                              "rollers_verified": int(local.shape[1]), "groups": policy.groups,
                              "numpy": {"path": str(out / "policy.npz"), "max_abs_diff": 0.0},
                              "torch": {"max_abs_diff": float(np.max(np.abs(t_act - ref)))}}
    if onnx and onnx_available():
        buf = io.BytesIO()
        axes = {"local": {0: "batch"}, "action": {0: "batch"}}
        if policy.groups == 1:  # a shared policy takes any number of rollers
            axes = {"local": {0: "batch", 1: "rollers"}, "action": {0: "batch", 1: "rollers"}}
        torch.onnx.export(module, (torch.from_numpy(local[:1]),), buf, input_names=["local"], output_names=["action"],
                          dynamic_axes=axes, opset_version=17, dynamo=False)
        path = atomic_write_bytes(out / "policy.onnx", buf.getvalue())
        o_act = onnx_session(path).run(None, {"local": local})[0]
        report["onnx"] = {"path": str(path), "max_abs_diff": float(np.max(np.abs(o_act - ref)))}
        if policy.groups == 1:  # and on a six-roller line
            six = np.concatenate([local, local], axis=1)
            report["onnx"]["six_rollers_max_abs_diff"] = float(np.max(np.abs(onnx_session(path).run(
                None, {"local": six})[0] - policy(six))))
    elif onnx:
        report["onnx"] = {"skipped": "onnx/onnxruntime not installed (pip install 'r2r-toolkit[export]')"}
    report["time"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    atomic_write_json(out / "export.json", report)
    for key in ("torch", "onnx"):
        for k, diff in report.get(key, {}).items():
            if k.endswith("max_abs_diff") and diff > atol:
                raise ConfigError(f"export {key}: {k} = {diff:.3g} > atol={atol}")
    print(f"exported {src} -> {out} (policy.npz" + (", policy.onnx" if "path" in report.get("onnx", {}) else "")
          + f"); verified on {len(local)} local observations against the numpy policy: torch max |diff| "
          f"{report['torch']['max_abs_diff']:.2e}"
          + (f", onnx {report['onnx']['max_abs_diff']:.2e}" if "max_abs_diff" in report.get("onnx", {}) else ""))
    return report


def is_marl_checkpoint(checkpoint: Any) -> bool:
    """Whether ``checkpoint`` is a multi-agent run dir or one of its policy files."""
    if checkpoint is None:
        return False
    p = Path(str(checkpoint)).expanduser()
    if p.is_dir():
        return (p / "best_policy.npz").is_file() or (p / "last_policy.npz").is_file()
    if p.suffix != ".npz" or not p.is_file():
        return False
    try:
        with np.load(p, allow_pickle=False) as d:
            return "format" in d.files and str(d["format"]).startswith("r2r_marl_policy")
    except (OSError, ValueError):
        return False
