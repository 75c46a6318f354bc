"""A model-based controller under a learned residual: ``algo.base=lqr`` (fast / residual SAC).

The paper's SAC adds its action to the feed-forward torque of the reference (``base=feedforward``:
a zero action is the feed-forward). With ``base=lqr`` the learned action is a residual on the
tuned LQR instead (``conf/controller/lqr.yaml``, designed on the design line): the line receives
``clip(a_LQR(s) + scale a_residual(s), -1, 1)`` (``algo.residual_scale``, the residual's authority,
default 1: the whole action range), so a zero residual scores exactly as the LQR (residual
policy learning: Johannink et al. 2019, Silver et al. 2018). It is a labelled variant
(``algo=residual_sac_lqr``), not the paper's learner: it starts from a controller that already
knows the line's model.

The base must be a function of the observation alone (the critic's ``Q(s, a_residual)`` stays
Markov), so an LQR with integral action (an internal state) is refused. The tuned LQR has none.
A saved actor carries the base's settings (``base``, ``base_settings`` in ``actor.npz``), and
:class:`~r2r_toolkit.controllers.learned.NumpyPolicyController` rebuilds it on the plant it is
given, as the LQR baseline is built.
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any, Optional

import numpy as np

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec

BASES = ("feedforward", "lqr")
#: the LQRController arguments a base keeps (conf/controller/lqr.yaml's, without Hydra's keys)
LQR_KEYS = ("q_tension", "q_velocity", "r", "augment_ema", "integral", "q_integral", "q_filter",
            "design_point", "design_tension", "design_v0")


def tuned_lqr_settings() -> dict[str, Any]:
    """``conf/controller/lqr.yaml``'s design settings (the tuned LQR every table scores)."""
    from omegaconf import OmegaConf

    from r2r_toolkit.controllers.factory import controller_yaml

    node = OmegaConf.to_container(controller_yaml("lqr"), resolve=True)
    return {k: node[k] for k in LQR_KEYS if k in node}


class LQRBase:
    """The LQR action of centralised observations, for a residual to be added to.

    Parameters
    ----------
    plant, spec
        The design line and the task (as every controller is built).
    settings : dict
        :class:`~r2r_toolkit.controllers.lqr.LQRController` arguments (:data:`LQR_KEYS`).
    residual_scale : float
        The residual's authority in (0, 1]: the line receives ``clip(a_LQR + residual_scale a, -1, 1)``
        for a learner action ``a`` in [-1, 1]^N.

    Raises
    ------
    ValueError
        One line, for ``integral=true`` (a stateful base) or an unknown setting.
    """

    name = "lqr"

    def __init__(self, plant: PlantParams, spec: TaskSpec, settings: dict[str, Any], residual_scale: float = 1.0) -> None:
        from r2r_toolkit.controllers.lqr import LQRController

        unknown = sorted(set(settings) - set(LQR_KEYS))
        if unknown:
            raise ValueError(f"base_settings: unknown LQR setting {unknown[0]!r}; allowed: {', '.join(LQR_KEYS)}")
        if bool(settings.get("integral", False)):
            raise ValueError("base_settings.integral=true: a residual's base must be stateless (an LQR without integral action)")
        if not (np.isfinite(float(residual_scale)) and 0.0 < float(residual_scale) <= 1.0):
            raise ValueError(f"algo.residual_scale={residual_scale}: must be in (0, 1]")
        self.settings = dict(settings)
        self.residual_scale = float(residual_scale)
        self.lqr = LQRController(plant, spec, **self.settings)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """LQR actions (B, N) in [-1, 1] of observations (B, 7N+1) (or (7N+1,) -> (N,)).

        Vectorised over the batch: the observations are decoded and the state formed as
        :meth:`LQRController.act` does, and the rows that share a reference share its design (the
        controller's cache).
        """
        from r2r_toolkit.controllers.base import decode_observation
        from r2r_toolkit.controllers.lqr import reference_key, scaled_deviation

        x = np.asarray(obs, dtype=np.float64)
        lqr, n = self.lqr, self.lqr.n
        d = decode_observation(x.reshape(-1, x.shape[-1]), lqr.spec, n)
        z = np.atleast_2d(scaled_deviation(d, lqr.spec))
        if lqr.nominal_model.augment_ema:
            z = np.concatenate([z, np.atleast_2d(d.prev_action)], axis=1)
        T_ref, v_ref = np.atleast_2d(d.T_ref), np.atleast_2d(d.v_ref)
        groups: dict[bytes, list[int]] = {}
        for i in range(len(z)):
            groups.setdefault(reference_key(T_ref[i], v_ref[i]), []).append(i)
        out = np.empty((len(z), n))
        for idx in groups.values():
            K = lqr.model_for(SimpleNamespace(T_ref=T_ref[idx[0]], v_ref=v_ref[idx[0]])).K
            out[idx] = -(z[idx] @ K.T)
        return np.clip(out, -1.0, 1.0).reshape(*x.shape[:-1], n)

    def combine(self, obs: np.ndarray, residual: np.ndarray) -> np.ndarray:
        """What the line receives: ``clip(a_LQR(obs) + residual_scale residual, -1, 1)`` (float64)."""
        return np.clip(self(obs) + self.residual_scale * np.asarray(residual, dtype=np.float64), -1.0, 1.0)

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``actor.npz`` entries that rebuild this base (:func:`base_from_arrays`)."""
        return {"base": np.asarray(self.name), "base_settings": np.asarray(json.dumps(self.settings, sort_keys=True)),
                "residual_scale": np.asarray(self.residual_scale)}


def make_base(name: str, plant: PlantParams, spec: TaskSpec,
              settings: Optional[dict[str, Any]] = None, residual_scale: float = 1.0) -> Optional[LQRBase]:
    """The base of ``algo.base=name``: None for ``feedforward`` (the paper's), else an :class:`LQRBase`
    (``settings``: the tuned LQR's when None). A residual on the feed-forward keeps the whole action
    range (``residual_scale`` 1), as the paper's."""
    if name not in BASES:
        raise ValueError(f"algo.base={name!r}: must be one of {', '.join(BASES)}")
    if name == "feedforward":
        if float(residual_scale) != 1.0:
            raise ValueError(f"algo.residual_scale={residual_scale}: only with algo.base=lqr (the feed-forward's residual is the paper's whole action)")
        return None
    return LQRBase(plant, spec, tuned_lqr_settings() if settings is None else settings, residual_scale)


def base_from_arrays(arrays: Any, plant: PlantParams, spec: TaskSpec) -> Optional[LQRBase]:
    """The base a saved actor names (``base``, ``base_settings``), or None (a residual on the feed-forward)."""
    if "base" not in arrays:
        return None
    name = str(np.asarray(arrays["base"]))
    if name not in BASES:
        raise ValueError(f"actor base={name!r}: must be one of {', '.join(BASES)}")
    settings = json.loads(str(np.asarray(arrays["base_settings"]))) if "base_settings" in arrays else None
    scale = float(np.asarray(arrays["residual_scale"])) if "residual_scale" in arrays else 1.0
    return make_base(name, plant, spec, settings, scale)
