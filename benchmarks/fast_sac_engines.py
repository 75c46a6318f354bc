"""The fast SAC's two engines, and torch.compile of the autograd one, on the same batches.

Usage: python benchmarks/fast_sac_engines.py [--rounds 5] [--updates 100] [--threads 1] [--runs 1]

One BatchedSAC update per call, the paper's 3 x 256 ELU networks, batch 256, on the web line's
sizes (obs 22, action 3). Configurations are timed in interleaved rounds (round r runs each in
turn), so a load change hits all; the median per update and its ratio to the hand-written
engine are printed, in fp32 and bf16, with the CPU's features. ``autograd+compile`` wraps the
autograd losses in ``torch.compile`` (inductor); its backward then needs ``retain_graph`` on the
critic step, because the actor's loss reuses the actions of the critic's compiled graph.
"""

from __future__ import annotations

import argparse
import time

import torch


def main() -> None:
    from r2r_toolkit.cpu import cpu_label
    from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--runs", type=int, default=1, help="E, runs in lockstep")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"CPU: {cpu_label()}; torch {torch.__version__}, {args.threads} thread(s), E = {args.runs}")
    grad = torch.autograd.grad

    def make(engine: str, bf16: bool, compiled: bool) -> BatchedSAC:
        torch.manual_seed(0)
        sac = BatchedSAC(args.runs, SACHyper(obs_dim=22, act_dim=3, engine=engine, bf16=bf16))
        if compiled:
            sac.critic_loss = torch.compile(sac.critic_loss, dynamic=False)
            sac.actor_loss = torch.compile(sac.actor_loss, dynamic=False)
        return sac

    E, B = args.runs, 256
    g = torch.Generator().manual_seed(1)
    batch = (torch.randn(E, B, 22, generator=g), torch.rand(E, B, 3, generator=g) * 2 - 1,
             torch.randn(E, B, generator=g), torch.randn(E, B, 22, generator=g), torch.zeros(E, B),
             torch.randn(2, E, B, 3, generator=g))
    for bf16 in (False, True):
        cfgs = {"manual": (make("manual", bf16, False), False), "autograd": (make("autograd", bf16, False), False),
                "autograd+compile": (make("autograd", bf16, True), True)}
        times: dict[str, list[float]] = {k: [] for k in cfgs}
        for rnd in range(args.rounds + 1):  # round 0 warms up (and compiles)
            for name, (sac, retain) in cfgs.items():
                if retain:
                    torch.autograd.grad = lambda *a, **k: grad(*a, **{**k, "retain_graph": True})
                t0 = time.perf_counter()
                for _ in range(args.updates if rnd else 5):
                    sac.update(*batch)
                dt = (time.perf_counter() - t0) / (args.updates if rnd else 5)
                torch.autograd.grad = grad
                if rnd:
                    times[name].append(dt)
        med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
        print(f"{'bf16' if bf16 else 'fp32'}:")
        for k, v in med.items():
            print(f"  {k:17s} {1e3 * v:7.2f} ms per update   {v / med['manual']:.2f}x the hand-written engine")


if __name__ == "__main__":
    main()
