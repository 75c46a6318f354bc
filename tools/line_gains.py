"""Print the numbers docs/sac_diagnosis.md reads off the linearised line: the open-loop DC gain
from a sustained residual to the tension, and the tuned LQR's gain on each span's own error.

    python tools/line_gains.py [plant=three_section ...]   # Hydra overrides of `r2r eval`
"""

from __future__ import annotations

import sys

import numpy as np

from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
from r2r_toolkit.controllers.factory import build_controller


def main(overrides: list[str]) -> None:
    cfg = compose("eval", ["controller=lqr", *overrides])
    plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    lqr = build_controller(cfg.controller, plant, task, "lqr")  # conf/controller/lqr.yaml's tuned weights
    m, n = lqr.model, plant.n_sections
    dc = np.linalg.solve(np.eye(2 * n) - m.A, m.B)[:n] * task.T_range  # scaled state -> N
    print("open-loop DC gain, N of tension per unit of sustained residual (own roller):",
          np.round(dc.diagonal(), 1))
    print("tuned LQR gain on each span's own tension error, residual per N:",
          np.round(m.K[:, :n].diagonal() / task.T_range, 2))


if __name__ == "__main__":
    main(sys.argv[1:])
