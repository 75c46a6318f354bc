"""The learning-rate schedule PPO's fixed schedule lacks: linear to ``algo.lr_final`` over the run."""

from __future__ import annotations

from typing import Any, Optional


class LinearLR:
    """With ``schedule: fixed``, move the learning rate linearly to ``lr_final`` over the run.

    Update i (0-based, ``done`` before it) uses lr0 + (lr_final - lr0) i / max(iters - 1, 1).
    Late PPO iterates on this plant swing by several reward points at a constant rate; a
    decaying rate damps that. ``lr_final=None`` leaves the rate alone.
    """

    def __init__(self, runner: Any, lr_final: Optional[float], iters: int) -> None:
        self.done = 0
        if lr_final is None:
            return
        alg, update = runner.alg, runner.alg.update
        lr0 = float(alg.learning_rate)

        def decayed_update(*args: Any, **kwargs: Any) -> Any:
            lr = lr0 + (float(lr_final) - lr0) * self.done / max(iters - 1, 1)
            alg.learning_rate = lr
            for group in alg.optimizer.param_groups:
                group["lr"] = lr
            self.done += 1
            return update(*args, **kwargs)

        alg.update = decayed_update
