"""Build controllers from Hydra ``controller`` nodes (``_target_`` + ``_partial_: true``)."""

from __future__ import annotations

from typing import Any

from omegaconf import OmegaConf

from r2r_toolkit.controllers.base import Controller
from r2r_toolkit.errors import ConfigError
from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


class ControllerConfigError(ConfigError):
    """A controller option is missing or not allowed (one-line message)."""


def controller_options() -> list[str]:
    """Names of the configs in ``conf/controller/``."""
    from r2r_toolkit.config import group_options

    return group_options("controller")


def load_controller_node(root: Any, name: str) -> Any:
    """``conf/controller/<name>.yaml`` placed as ``root.controller`` of a copy of ``root``.

    Interpolations such as ``${checkpoint}`` resolve against ``root``.
    """

    valid = controller_options()
    if name not in valid:
        raise ControllerConfigError(f"controllers={name}: unknown controller; valid: {', '.join(valid)}")
    node = controller_yaml(name)
    cfg = OmegaConf.create(OmegaConf.to_container(root, resolve=False))
    OmegaConf.set_struct(cfg, False)
    cfg.controller = node
    return cfg.controller


def controller_yaml(name: str, _seen: tuple = ()) -> Any:
    """``conf/controller/<name>.yaml`` with its ``defaults`` (other controller configs) merged
    under it, as Hydra composes ``controller=<name>``, so a variant states only what it changes."""
    from r2r_toolkit.config import config_dir

    if name in _seen:
        raise ControllerConfigError(f"controller {name}: its defaults include itself")
    node = OmegaConf.load(config_dir() / "controller" / f"{name}.yaml")
    defaults = node.pop("defaults", None) or []
    base = OmegaConf.create({})
    for d in defaults:
        if str(d) != "_self_":
            base = OmegaConf.merge(base, controller_yaml(str(d), _seen + (name,)))
    return OmegaConf.merge(base, node)


SB3_TARGET = "r2r_toolkit.controllers.learned.SB3PolicyController"
NUMPY_TARGET = "r2r_toolkit.controllers.learned.NumpyPolicyController"


def _resolve_zoo(node: Any) -> Any:
    """``checkpoint=zoo:<name>``: the zoo's actor file, loaded as a numpy actor (also for ``controller=sac``)."""
    from r2r_toolkit.zoo import ZooError, is_zoo_ref, resolve

    ckpt = node.get("checkpoint")
    if not is_zoo_ref(ckpt):
        return node
    try:
        path = resolve(str(ckpt))
    except ZooError as err:
        raise ControllerConfigError(str(err)) from None
    node = OmegaConf.create(OmegaConf.to_container(node, resolve=True))
    if node.get("_target_") == SB3_TARGET:
        node._target_ = NUMPY_TARGET
        node.pop("device", None)
    node.checkpoint = str(path)
    return node


def build_controller(node: Any, plant: PlantParams, spec: TaskSpec, name: str) -> Controller:
    """Instantiate a controller node and give it the result name ``name``.

    Raises
    ------
    ControllerConfigError
        A needed checkpoint is null or missing, or a parameter is refused.
    """
    import os

    from hydra.utils import instantiate

    if "checkpoint" in node:
        node = _resolve_zoo(node)
        ckpt = node.checkpoint
        if ckpt is None:
            raise ControllerConfigError(f"checkpoint=null: controller {name} needs checkpoint=PATH")
        if not os.path.exists(str(ckpt)):
            raise ControllerConfigError(f"checkpoint={ckpt}: no such file")
    try:
        factory = instantiate(node)
        ctrl = factory(plant=plant, spec=spec)
    except ControllerConfigError:
        raise
    except Exception as err:  # Hydra wraps constructor errors; keep the first line
        msg = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        raise ControllerConfigError(f"controller {name}: {msg}") from None
    ctrl.name = name
    return ctrl
