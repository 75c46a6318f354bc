"""Run every benchmark once, each printing ratios against a peer measured in the same run.

Usage: python benchmarks/run_all.py [--out DIR] [--quick]
Writes each benchmark's output to DIR/<name>.txt (default benchmarks/results/) and prints it.
Timings depend on the machine and its load: compare ratios, not seconds, across machines.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

BENCHMARKS = {
    "env_step": ["--steps", "20000"],
    "batched_env": ["--threads", "1", "--line-steps", "200000", "--ppo-iterations", "3"],
    "mpc_solve": ["--steps", "500"],
    "inference_latency": ["--reps", "2000"],
    "train_throughput": ["--steps", "1000", "--threads", "1"],
    "fast_sac": ["--rounds", "5", "--threads", "1"],
    "fast_sac_duel": ["--mode", "duel", "--rounds", "30", "--sb3-steps", "25", "--steps", "100", "--batched-steps", "10",
                      "--threads", "1"],
    "fast_sac_engines": ["--rounds", "5", "--updates", "100", "--threads", "1"],
    "marl_throughput": ["--threads", "1"],
}
QUICK = {
    "env_step": ["--steps", "3000"],
    "batched_env": ["--threads", "1", "--num-envs", "1", "256", "--line-steps", "20000", "--ppo-iterations", "1"],
    "mpc_solve": ["--steps", "100"],
    "inference_latency": ["--reps", "200"],
    "train_throughput": ["--steps", "100", "--threads", "1"],
    "fast_sac": ["--rounds", "1", "--threads", "1", "--steps", "20", "--batched-steps", "5", "--warmup", "300"],
    "fast_sac_duel": ["--mode", "duel", "--rounds", "2", "--sb3-steps", "3", "--steps", "6", "--batched-steps", "2",
                      "--runs", "2", "--warmup", "300", "--threads", "1"],
    "fast_sac_engines": ["--rounds", "1", "--updates", "3", "--threads", "1"],
    "marl_throughput": ["--lines", "1", "8", "--line-steps", "400", "--train-steps", "0"],
}
SCRIPT = {"fast_sac_duel": "fast_sac"}  # entries that run another benchmark's script in another mode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--quick", action="store_true", help="tiny budgets (checks the scripts run)")
    ap.add_argument("--only", nargs="*", default=None, help="subset of: " + ", ".join(BENCHMARKS))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = QUICK if args.quick else BENCHMARKS
    failed = []
    for name, extra in table.items():
        if args.only and name not in args.only:
            continue
        script = SCRIPT.get(name, name)
        cmd = [sys.executable, str(HERE / f"{script}.py"), *extra]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        text = f"$ python benchmarks/{script}.py {' '.join(extra)}\n{res.stdout}"
        if res.returncode != 0:
            failed.append(name)
            text += f"\n[exit {res.returncode}]\n{res.stderr[-3000:]}"
        (out / f"{name}.txt").write_text(text)
        print(text + f"[{time.perf_counter() - t0:.0f} s]\n", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
