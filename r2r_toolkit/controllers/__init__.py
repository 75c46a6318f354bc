"""Controllers behind one interface: feed-forward, LQR, MPC, PI and learned policies."""

from r2r_toolkit.controllers.base import Controller, DecodedObservation, FeedforwardController, decode_observation

__all__ = ["Controller", "DecodedObservation", "FeedforwardController", "decode_observation"]
