"""The one interface every controller implements, learned or model-based.

A controller sees exactly what a policy sees: the centralised 7N+1 observation of the paper.
Model-based controllers decode the physical quantities from it with
:func:`decode_observation` (the normalisation is invertible), so every controller runs on
the same env, the same seeds and the same noise.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from r2r_toolkit.plant import PlantParams
from r2r_toolkit.task import TaskSpec


@dataclass(frozen=True)
class DecodedObservation:
    """Physical quantities in a centralised observation (arrays of shape (N,), or (B, N) for a
    batch of observations; SI units)."""

    T: np.ndarray  # tensions [N]
    v: np.ndarray  # velocities [m/s]
    T_ref: np.ndarray  # tension references [N]
    v_ref: np.ndarray  # velocity references [m/s]
    prev_action: np.ndarray  # filtered normalised action a~_{t-1}
    progress: float  # k / max_steps (an array (B,) for a batch)


def decode_observation(obs: np.ndarray, spec: TaskSpec, n: int) -> DecodedObservation:
    """Invert the observation normalisation (see :func:`r2r_toolkit.task.centralised_observation`);
    ``obs`` of 7N+1 values (one observation, any shape) or a batch (B, 7N+1)."""
    o = np.asarray(obs, dtype=np.float64)
    o = o.reshape(-1) if o.size == 7 * n + 1 else o.reshape(-1, 7 * n + 1)
    s = spec
    block = lambda j: o[..., j * n:(j + 1) * n]  # noqa: E731
    return DecodedObservation(
        T=block(0) * s.T_range + s.T_nominal,
        v=block(1) * s.v_range + s.v_nominal,
        T_ref=block(2) * s.T_range + s.T_nominal,
        v_ref=block(3) * s.v_range + s.v_nominal,
        prev_action=block(6).copy(),
        progress=float(o[7 * n]) if o.ndim == 1 else o[:, 7 * n].copy(),
    )


class Controller(ABC):
    """A feedback law from the centralised observation to a normalised action in [-1, 1]^N.

    Parameters
    ----------
    plant : PlantParams
        The line the controller is designed for.
    spec : TaskSpec
        The task (action scaling, EMA, normalisation) it acts through.
    """

    #: short name used in result files and tables
    name: str = "controller"
    #: whether the controller reads the episode's known reference schedule (see :meth:`set_schedule`)
    uses_schedule: bool = False

    def __init__(self, plant: PlantParams, spec: TaskSpec) -> None:
        self.plant = plant
        self.spec = spec
        self.n = plant.n_sections

    def reset(self) -> None:  # noqa: B027  (optional hook: stateless controllers keep it)
        """Clear internal state (integrators, warm starts) before an episode."""

    @abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Return the action of shape (N,) in [-1, 1] for one observation of shape (7N+1,)."""

    def set_schedule(self, schedule) -> None:  # noqa: B027  (optional hook)
        """Receive the episode's :class:`~r2r_toolkit.controllers.mpc_qp.KnownSchedule` (called at each reset
        when ``uses_schedule``)."""

    def decode(self, obs: np.ndarray) -> DecodedObservation:
        return decode_observation(obs, self.spec, self.n)

    def stats(self) -> dict:
        """Controller-specific diagnostics of the last episode (solve times, fallbacks...)."""
        return {}


class FeedforwardController(Controller):
    """Zero residual: only the feed-forward torque of the reference (the floor to beat)."""

    name = "feedforward"

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.n)
