# Feed-forward torque of the reference only (zero residual): the floor every controller must beat.
_target_: r2r_toolkit.controllers.base.FeedforwardController
_partial_: true
