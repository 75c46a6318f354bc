"""Multi-agent env throughput: the PettingZoo path against the batched torch line, and training.

    python benchmarks/marl_throughput.py                     # lines 1 8 64 256, both backends
    python benchmarks/marl_throughput.py --lines 1 64 --train-steps 20000

The peer is one line through the PettingZoo ``R2RParallelEnv`` (dict actions in, dicts out),
measured in this run; every row prints its ratio to it. Rows step the lines as the multi-agent
learners do (:mod:`r2r_toolkit.training.marl.lines`: auto-resets, local observations, per-roller
rewards) with small random actions. "Line steps" are control periods of one line; each carries
N = 3 agent steps. The training rows are whole ``algo=mappo`` / ``algo=isac`` runs (rollouts or
replay, updates, evaluations) at their default sizes on the batched backend.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time

import numpy as np
import torch


def backend_steps_per_s(backend: str, lines: int, steps: int) -> float:
    """Line steps/s of ``lines`` lines through ``backend`` (auto-resets included)."""
    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg
    from r2r_toolkit.task import ReferenceDistribution
    from r2r_toolkit.training.marl.lines import make_rollers

    cfg = compose("train", [])
    plant, spec = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
    env = make_rollers(backend, plant, spec, ReferenceDistribution(), lines, 0.0, np.random.default_rng(0))
    gen = torch.Generator().manual_seed(0)
    acts = [0.05 * torch.randn(lines, plant.n_sections, generator=gen) for _ in range(16)]
    for i in range(5):
        env.step(acts[i])
    t0 = time.perf_counter()
    for i in range(steps):
        env.step(acts[i % 16])
    return lines * steps / (time.perf_counter() - t0)


def train_steps_per_s(algo: str, steps: int) -> float:
    """Line steps/s of a whole training run (selection evaluations included) at ``steps`` line steps."""
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.marl.run import train

    cfg = compose("train", [f"algo={algo}", "seed=0", f"algo.total_timesteps={steps}", f"algo.eval_every={steps}",
                            "algo.learning_starts=1000", "progress_bar=false"])
    with tempfile.TemporaryDirectory() as d, contextlib.redirect_stdout(io.StringIO()):  # its summary line
        return float(train(cfg, d)["env_steps_per_s"])


def main() -> None:
    from r2r_toolkit.cpu import cpu_label

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lines", type=int, nargs="+", default=[1, 8, 64, 256])
    ap.add_argument("--line-steps", type=int, default=20_000, help="line steps per row (approx.)")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--train-steps", type=int, default=20_000, help="line steps of each training row; 0 skips them")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"cpu: {cpu_label()}; torch_threads={torch.get_num_threads()} torch={torch.__version__}")
    base = backend_steps_per_s("pettingzoo", 1, max(200, args.line_steps // 10))
    print(f"{'path':<40}{'line steps/s':>14}{'agent steps/s':>15}{'x PettingZoo':>14}")
    print(f"{'pettingzoo, 1 line':<40}{base:>14,.0f}{3 * base:>15,.0f}{1.0:>14.2f}")
    for backend in ("pettingzoo", "batched"):
        for n in args.lines:
            if backend == "pettingzoo" and n == 1:
                continue
            steps = max(20, args.line_steps // n // (10 if backend == "pettingzoo" else 1))
            sps = backend_steps_per_s(backend, n, steps)
            print(f"{f'{backend}, {n} lines':<40}{sps:>14,.0f}{3 * sps:>15,.0f}{sps / base:>14.2f}")
    if args.train_steps > 0:
        for algo in ("mappo", "isac"):
            sps = train_steps_per_s(algo, args.train_steps)
            print(f"{f'train algo={algo} (batched, defaults)':<40}{sps:>14,.0f}{3 * sps:>15,.0f}{sps / base:>14.2f}")


if __name__ == "__main__":
    main()
