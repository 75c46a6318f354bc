"""Env steps/s of SB3 SAC and of the fast SAC with the paper's settings, measured interleaved.

Peer measured in the same process: Stable-Baselines3 SAC (``model.learn``, networks 3 x 256 ELU,
batch 256, one gradient step per env step). Ours: :class:`FastSACTrainer` in fp32 and bf16
autocast, with one run and with E runs in lockstep. Each configuration first runs past its
warm-up (``--warmup`` random steps, then a few updates); then the configurations take turns,
``--rounds`` times, so load from other jobs on the machine hits all of them alike. Reported:
median env steps/s per run, the ratio to SB3, and the implied hours per 500k-step seed and for
a 9-run ablation (SB3: 9 runs one after another; ours: the E-run batch, repeated 9/E times).

Run: ``python benchmarks/fast_sac.py [--rounds 3 --steps 100 --batched-steps 30 --runs 9 --threads 1]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100, help="env steps per round, one-run configs")
    ap.add_argument("--batched-steps", type=int, default=30, help="env steps per round, E-run configs")
    ap.add_argument("--runs", type=int, default=9, help="E for the lockstep configs")
    ap.add_argument("--warmup", type=int, default=1000, help="random steps before updates start")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    from stable_baselines3 import SAC

    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule
    from r2r_toolkit.training.networks import orthogonal_init, policy_kwargs

    ref = ReferenceDistribution()
    env = CentralisedR2REnv(reference=ref)
    model = SAC("MlpPolicy", env, learning_rate=3e-4, gamma=0.99, tau=0.005, batch_size=256,
                learning_starts=args.warmup, buffer_size=100_000, ent_coef="auto",
                policy_kwargs=policy_kwargs([256] * 3, "elu"), seed=0, device="cpu", verbose=0)
    orthogonal_init(model.policy)
    model.learn(args.warmup + 20)

    cur = Curriculum("vanilla", (Phase(1.0, ref),))
    sched = Schedule(total_timesteps=10 ** 9, learning_starts=args.warmup, batch_size=256, buffer_size=100_000,
                     eval_freq=0, checkpoint_freq=0)

    def ours(E: int, bf16: bool) -> FastSACTrainer:
        tr = FastSACTrainer([RunSpec(s, cur) for s in range(E)], PlantParams(), TaskSpec(), schedule=sched,
                            verbose=0, bf16=bf16)
        for _ in range(args.warmup + 5):
            tr.step()
        return tr

    def sb3_run(n: int) -> None:
        model.learn(n, reset_num_timesteps=False)

    configs = {"sb3": (1, args.steps, sb3_run)}
    for E, n in ((1, args.steps), (args.runs, args.batched_steps)):
        for bf16 in (False, True):
            tr = ours(E, bf16)
            configs[f"fast_{'bf16' if bf16 else 'fp32'}_E{E}"] = (E, n, lambda k, tr=tr: [tr.step() for _ in range(k)])
    rates: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(args.rounds):
        for key, (_, n, fn) in configs.items():
            t0 = time.perf_counter()
            fn(n)
            rates[key].append(n / (time.perf_counter() - t0))  # batched env steps/s = per-run steps/s
    base = statistics.median(rates["sb3"])
    rows = []
    for key, (E, _, _) in configs.items():
        r = statistics.median(rates[key])
        rows.append({"config": key, "runs": E, "steps_per_s_per_run": r, "steps_per_s_total": r * E,
                     "ratio_vs_sb3_per_run": r / base, "ratio_vs_sb3_total": r * E / base,
                     "hours_per_500k_seed": 500_000 / r / 3600,
                     "hours_9_run_ablation": 500_000 / r / 3600 * (9 / E if E > 1 else 9),
                     "rounds": [round(x, 2) for x in rates[key]]})
    print(f"{'config':18s} {'runs':>4s} {'steps/s/run':>11s} {'total':>8s} {'x SB3 run':>9s} "
          f"{'x SB3 tot':>9s} {'h/500k':>7s} {'h 9-run':>8s}")
    for r in rows:
        print(f"{r['config']:18s} {r['runs']:4d} {r['steps_per_s_per_run']:11.1f} {r['steps_per_s_total']:8.1f} "
              f"{r['ratio_vs_sb3_per_run']:9.2f} {r['ratio_vs_sb3_total']:9.2f} {r['hours_per_500k_seed']:7.2f} "
              f"{r['hours_9_run_ablation']:8.2f}")
    print(json.dumps({"threads": args.threads, "rows": rows}))


if __name__ == "__main__":
    main()
