"""The web-line plant: parameters, batched dynamics, equilibria and linearisation."""

from r2r_toolkit.plant.dynamics import Coefficients, Plant, coefficients, derivatives, step
from r2r_toolkit.plant.linearization import (
    LinearModel,
    controllability_rank,
    discretize,
    linearize,
    linearize_at_reference,
)
from r2r_toolkit.plant.params import PlantConfigError, PlantParams
from r2r_toolkit.plant.steady_state import equilibrium, feedforward_torque, steady_state_velocity

__all__ = [
    "Coefficients", "LinearModel", "Plant", "PlantConfigError", "PlantParams", "coefficients",
    "controllability_rank", "derivatives", "discretize", "equilibrium", "feedforward_torque",
    "linearize", "linearize_at_reference", "step", "steady_state_velocity",
]
