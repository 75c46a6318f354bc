# Per-step time of the condensed MPC beside the same QP in cvxpy (benchmarks/mpc_solve.py).
title: "MPC solve time: the condensed solver beside its cvxpy reference"
description: >
  One seeded episode per plant and case, each controller driving its own env; `mpc` is the
  default (`controller=mpc`), `mpc_cvxpy` the same QP in cvxpy. The action difference is that of
  two closed loops (round-off amplified by the loop gain); on identical observations the two agree
  to 1e-6 or better at every step (`tests/test_controllers.py`). The 10 ms control period is the
  real-time budget.
runs:
  - name: bench
    command: OMP_NUM_THREADS=1 python benchmarks/mpc_solve.py
    stdout: mpc_solve.txt
tables:
  - kind: output
    runs: [bench]
    speed: true
