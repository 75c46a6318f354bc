"""Controllers behind one interface: feed-forward, LQR, MPC, PI and learned policies."""

from r2r_toolkit.controllers.base import (
           Controller,
           DecodedObservation,
           FeedforwardController,
           decode_observation,
)
from r2r_toolkit.controllers.lqr import LQRController
from r2r_toolkit.controllers.mpc import MPCController
from r2r_toolkit.controllers.mpc_cvxpy import CvxpyMPCController
from r2r_toolkit.controllers.mpc_qp import KnownSchedule
from r2r_toolkit.controllers.pi import PIController

__all__ = ["Controller", "CvxpyMPCController", "KnownSchedule", "DecodedObservation", "FeedforwardController", "LQRController", "MPCController",
           "PIController", "decode_observation"]
