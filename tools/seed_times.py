"""Wall time per seed of the training runs under a folder (their summary.json), with the CPU.

    python tools/seed_times.py <folder holding run folders>

Prints one row per run (training only, from its summary.json; the final scoring is not counted)
and the median, then the CPU they ran on (its features name what the kernels used).
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

from r2r_toolkit.cpu import cpu_label


def main() -> None:
    root = Path(sys.argv[1]).resolve()
    rows = []
    for summ in sorted([*root.glob("*/summary.json"), *root.glob("*/*/summary.json")]):
        d = json.loads(summ.read_text())
        if "wall_time_s" in d and "seed" in d:
            rows.append((int(d["seed"]), int(d["timesteps"]), float(d["wall_time_s"])))
    if not rows:
        sys.exit(f"error: {root}: no training run's summary.json under it")
    print("seed      env steps  training wall time (min)")
    for seed, steps, wall in sorted(rows):
        print(f"{seed:<9} {steps:>9}  {wall / 60:6.2f}")
    print(f"median    {'':>9}  {statistics.median(w for *_, w in rows) / 60:6.2f}  over {len(rows)} runs")
    print(f"CPU: {cpu_label()}")


if __name__ == "__main__":
    main()
