"""Physical limits of a case on a plant: LPs/QPs over the linearised line (cvxpy + Clarabel).

See docs/bounds.md for what each bound means and what is (and is not) a true lower bound;
:mod:`r2r_toolkit.bounds.report` renders them as tables.
"""

from r2r_toolkit.bounds.compute import (
    BoundOptions,
    compute_bounds,
    front_plan,
    literal_feasibility,
    load_bounds,
    save_bounds,
)
from r2r_toolkit.bounds.horizon import AffineHorizon
from r2r_toolkit.bounds.noise import noise_floor, noise_gain
from r2r_toolkit.bounds.reward import linear_law_reward, reward_bound
from r2r_toolkit.bounds.rise import RiseSolution, StateBound, min_rise_time, min_time_to
from r2r_toolkit.bounds.tracking import min_tracking_error

__all__ = [
    "AffineHorizon", "BoundOptions", "RiseSolution", "StateBound", "compute_bounds", "front_plan",
    "linear_law_reward", "literal_feasibility", "load_bounds", "min_rise_time", "min_time_to", "min_tracking_error",
    "noise_floor", "noise_gain", "reward_bound", "save_bounds",
]
