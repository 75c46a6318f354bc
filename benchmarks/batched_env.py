"""Env steps per second: the batched torch line against the single Gymnasium env, and PPO.

    python benchmarks/batched_env.py                       # CPU, num_envs 1 256 4096 16384
    python benchmarks/batched_env.py --device cuda --num-envs 4096 65536
    python benchmarks/batched_env.py --threads 2 --ppo-iterations 5

Every number is measured in this run: the Gymnasium ``CentralisedR2REnv`` (one line, numpy)
is the peer, and each batched row prints its ratio to it. "Env steps" are line steps (one
control period of one line). The PPO row is rsl-rl's OnPolicyRunner on the centralised view
(collection and update together).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import torch


def gym_steps_per_s(steps: int) -> float:
    """Steps/s of the single-line Gymnasium env with zero actions (feed-forward only)."""
    from r2r_toolkit.envs.centralised import CentralisedR2REnv

    env = CentralisedR2REnv()
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def batched_steps_per_s(num_envs: int, steps: int, device: str) -> float:
    """Line steps/s of :class:`R2RVecEnv` (auto-resets included) with zero actions."""
    from r2r_toolkit.envs.rsl_rl_env import R2RVecEnv

    env = R2RVecEnv(num_envs=num_envs, device=device, seed=0)
    env.episode_length_buf = torch.randint(0, env.max_episode_length, (num_envs,))  # staggered resets
    a = torch.zeros(num_envs, env.num_actions, device=device)
    for _ in range(5):  # warm-up
        env.step(a)
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(a)
    _sync(device)
    return num_envs * steps / (time.perf_counter() - t0)


def ppo_steps_per_s(num_envs: int, iterations: int, device: str) -> float:
    """Line steps/s of a PPO run (rollouts + updates) on the centralised view."""
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.ppo import train_ppo

    cfg = compose(None, ["+plant=three_section", "+task=paper", "+algo=ppo", "+seed=0",  # type: ignore[arg-type]
                         f"algo.num_envs={num_envs}", f"algo.max_iterations={iterations}",
                         f"algo.device={device}", f"algo.torch_threads={torch.get_num_threads()}",
                         "algo.eval_episodes=0"])
    with tempfile.TemporaryDirectory() as d:
        summary = train_ppo(cfg, d)
    return summary["env_steps_per_s"]


def _sync(device: str) -> None:
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--num-envs", type=int, nargs="+", default=[1, 256, 4096, 16384])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--gym-steps", type=int, default=3000)
    ap.add_argument("--line-steps", type=int, default=400_000, help="line steps per batched row (approx.)")
    ap.add_argument("--ppo-envs", type=int, default=512)
    ap.add_argument("--ppo-iterations", type=int, default=3, help="0 skips the PPO row")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"device={args.device} torch_threads={torch.get_num_threads()} torch={torch.__version__}")
    base = gym_steps_per_s(args.gym_steps)
    print(f"{'env':<34}{'line steps/s':>14}{'x gym':>10}")
    print(f"{'gymnasium CentralisedR2REnv (1)':<34}{base:>14,.0f}{1.0:>10.2f}")
    for n in args.num_envs:
        steps = max(20, min(2000, args.line_steps // n))
        sps = batched_steps_per_s(n, steps, args.device)
        print(f"{f'batched torch, num_envs={n}':<34}{sps:>14,.0f}{sps / base:>10.2f}")
    if args.ppo_iterations > 0:
        sps = ppo_steps_per_s(args.ppo_envs, args.ppo_iterations, args.device)
        print(f"{f'PPO train, num_envs={args.ppo_envs}':<34}{sps:>14,.0f}{sps / base:>10.2f}")


if __name__ == "__main__":
    main()
