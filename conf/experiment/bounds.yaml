# The physical bounds of both test cases: what no controller can beat (docs/bounds.md).
# Each `r2r bound` takes about 2.5 min of one CPU core.
title: "Physical bounds (what no controller can beat)"
description: >
  Lower bounds of the paper's metrics under the paper's own parameters (the torque limit, the EMA
  filter and the noise are part of every bound). Definitions and which bound is rigorous:
  [bounds.md](bounds.md); the paper's claims against them: [reproduction.md](reproduction.md).
runs:
  - name: nominal
    command: r2r bound case=nominal
  - name: step
    command: r2r bound case=step
tables:
  - kind: bounds
    runs: [nominal, step]
