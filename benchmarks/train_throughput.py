"""SB3 SAC training throughput with the paper's settings, and the implied hours per 500k-step seed.

Measured in one run: (1) the raw env step rate of the centralised env under random actions (the
in-run peer: what the simulator alone costs), (2) SAC's warm-up rate (uniform random actions,
replay-buffer inserts, no updates) and (3) SAC's learning rate (one gradient step of the actor,
both critics and the temperature per env step, batch 256, 3x256 ELU networks). The ratio
learning/raw says how much of the training time is the networks. Torch threads: 1 by default
(the paper trained on a laptop GPU; pass --device cuda there).

Run: ``python benchmarks/train_throughput.py [--steps 2000] [--threads 1] [--device cpu]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="learning steps timed (after warm-up)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--net-arch", default="256,256,256")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    from r2r_toolkit.config import compose
    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.training.sac import build_model, make_vec_env

    # (1) raw env, random actions
    env = CentralisedR2REnv()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    n_raw = 20000
    t0 = time.perf_counter()
    for _ in range(n_raw):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 3))
        if term or trunc:
            env.reset()
    raw = n_raw / (time.perf_counter() - t0)

    arch = "[" + args.net_arch + "]"
    warm = 2000
    cfg = compose("train", ["algo=sac", f"algo.net_arch={arch}", f"algo.learning_starts={warm}", f"algo.device={args.device}",
                            "verbose=0"])
    vec = make_vec_env(cfg, None)
    model = build_model(cfg, vec, seed=0)
    # (2) warm-up (random actions through SB3's collection loop)
    t0 = time.perf_counter()
    model.learn(warm, reset_num_timesteps=False)
    warm_rate = warm / (time.perf_counter() - t0)
    # (3) learning: 1 gradient step per env step
    t0 = time.perf_counter()
    model.learn(args.steps, reset_num_timesteps=False)
    learn_rate = args.steps / (time.perf_counter() - t0)

    total, starts = int(cfg.algo.total_timesteps), 10_000
    hours = (starts / warm_rate + (total - starts) / learn_rate) / 3600
    res = {"machine": platform.processor() or platform.machine(), "torch_threads": args.threads,
           "device": args.device, "net_arch": args.net_arch, "batch_size": int(cfg.algo.batch_size),
           "raw_env_steps_per_s": raw, "sac_warmup_steps_per_s": warm_rate, "sac_learning_steps_per_s": learn_rate,
           "learning_over_raw": learn_rate / raw, "hours_per_500k_seed": hours}
    print(f"raw env (random actions):        {raw:10.0f} steps/s  (peer)")
    print(f"SAC warm-up (no updates):        {warm_rate:10.0f} steps/s  ({warm_rate / raw:.3f} x raw)")
    print(f"SAC learning (1 update / step):  {learn_rate:10.1f} steps/s  ({learn_rate / raw:.4f} x raw)")
    print(f"implied time for one 500k-step seed: {hours:.2f} h (paper: 4-6 h per seed on an RTX 4080 laptop GPU)")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
