"""Env step rate: the centralised Gymnasium env, the PettingZoo env and the batched core.

Peer measured in the same run: Gymnasium's ``Pendulum-v1`` (a one-state classic-control env),
so the ratios say what the web line costs relative to the cheapest standard env on this
machine. Run: ``python benchmarks/env_step.py [--steps 20000]``.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import r2r_toolkit
from r2r_toolkit.envs import build_line_task
from r2r_toolkit.task import ReferenceDistribution


def rate_gym(env: gym.Env, steps: int) -> float:
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def rate_parallel(steps: int) -> float:
    env = r2r_toolkit.parallel_env()
    env.reset(seed=0)
    actions = {a: np.zeros(1, np.float32) for a in env.possible_agents}
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
        if not env.agents:
            env.reset()
    return steps / (time.perf_counter() - t0)


def rate_batched(n_envs: int, steps: int) -> float:
    """Env steps/s (batch size x batched steps per second) of the numpy LineTask."""
    line = build_line_task(n_envs=n_envs, reference=ReferenceDistribution())
    rng = np.random.default_rng(0)
    line.reset(rng)
    a = np.zeros((n_envs, line.n))
    t0 = time.perf_counter()
    for _ in range(steps):
        res = line.step(a)
        done = res.terminated | res.truncated
        if done.any():
            line.reset(rng, done)
    return n_envs * steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    n = args.steps
    peer = rate_gym(gym.make("Pendulum-v1"), n)
    rows = {"Pendulum-v1 (peer)": peer, "R2R-v0 (gym.make, 3 sections)": rate_gym(gym.make("R2R-v0"), n),
            "R2R parallel env (PettingZoo, 3 agents)": rate_parallel(n)}
    for b in (1, 64, 1024):
        rows[f"LineTask batched numpy, n_envs={b}"] = rate_batched(b, max(n // b, 200))
    print(f"{'env':45s} {'env steps/s':>14s} {'x peer':>8s}")
    for name, r in rows.items():
        print(f"{name:45s} {r:14,.0f} {r / peer:8.2f}")
    print(json.dumps({k: round(v, 1) for k, v in rows.items()}))


if __name__ == "__main__":
    main()
