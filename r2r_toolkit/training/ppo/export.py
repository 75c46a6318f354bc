"""The deterministic actor as plain tensors plus its JSON architecture (what ``r2r eval controller=ppo`` loads)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, Optional, Union

import torch

from r2r_toolkit.controllers.ppo_policy import (
    ACTIVATIONS,
    POLICY_FILE,
    POLICY_FORMAT,
    POLICY_META,
    PPOConfigError,
)
from r2r_toolkit.training.checkpoint import atomic_write_bytes

PathLike = Union[str, Path]


def plain_actor_data(model: Any) -> tuple[list, Optional[dict], dict]:
    """(layers, normaliser, tensors) of an rsl-rl ``as_jit()`` MLP actor: JSON plus plain tensors.

    Raises
    ------
    PPOConfigError
        The actor is not normaliser (empirical or none) + Linear/activation MLP + mean output.
    """
    layers, tensors = [], {}
    for i, m in enumerate(model.mlp):
        if isinstance(m, torch.nn.Linear):
            layers.append({"type": "linear", "in": m.in_features, "out": m.out_features})
            tensors[f"mlp.{i}.weight"] = m.weight.detach().cpu().clone()
            tensors[f"mlp.{i}.bias"] = m.bias.detach().cpu().clone()
        elif type(m).__name__ in ACTIVATIONS and type(m) is getattr(torch.nn, type(m).__name__):
            if type(m).__name__ in ("ELU", "CELU", "LeakyReLU") and getattr(m, "alpha", getattr(m, "negative_slope", None)) \
                    not in (1.0, 0.01):
                raise PPOConfigError(f"policy export: {m} has a non-default parameter")
            layers.append({"type": "activation", "name": type(m).__name__})
        else:
            raise PPOConfigError(f"policy export: layer {i} ({type(m).__name__}) is not Linear or a known activation")
    if type(model.deterministic_output).__name__ not in ("_IdentityDeterministicOutput", "Identity"):
        raise PPOConfigError(f"policy export: output {type(model.deterministic_output).__name__} is not the mean itself")
    norm = model.obs_normalizer
    if isinstance(norm, torch.nn.Identity):
        return layers, None, tensors
    if not all(hasattr(norm, k) for k in ("_mean", "_std", "eps")):
        raise PPOConfigError(f"policy export: observation normaliser {type(norm).__name__} is not supported")
    tensors["obs_normalizer.mean"] = norm._mean.detach().cpu().reshape(-1).clone()
    tensors["obs_normalizer.std"] = norm._std.detach().cpu().reshape(-1).clone()
    return layers, {"eps": float(norm.eps)}, tensors


def export_policy(runner: Any, env: Any, run_dir: PathLike, model: Any = None, name: str = POLICY_FILE,
                  extra: Optional[dict] = None) -> Path:
    """Write the deterministic actor as plain tensors plus its JSON architecture into ``run_dir``.

    ``model`` is an ``as_jit()`` copy of the actor (default: the runner's current actor);
    ``name`` the weights file (``policy.pt`` is what :class:`~r2r_toolkit.controllers.ppo_policy.PPOPolicyController` loads);
    its metadata goes beside it as ``<stem>.json`` (``policy.json`` for ``policy.pt``), with
    ``extra`` added.
    """
    run_dir = Path(run_dir)
    model = (model if model is not None else runner.alg.get_policy().as_jit()).to("cpu").eval()
    layers, normaliser, tensors = plain_actor_data(model)
    buf = io.BytesIO()
    torch.save(tensors, buf)
    atomic_write_bytes(run_dir / name, buf.getvalue())
    meta = {"view": env.view, "n_sections": env.n,
            "obs_dim": int(env.get_observations()["policy"].shape[-1]),
            "format": POLICY_FORMAT, "layers": layers, "normaliser": normaliser,
            "source": "rsl_rl PPO", **(extra or {})}
    meta_name = POLICY_META if name == POLICY_FILE else Path(name).with_suffix(".json").name
    atomic_write_bytes(run_dir / meta_name, json.dumps(meta, indent=2).encode())
    return run_dir / name
