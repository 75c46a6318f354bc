"""Env steps/s of SB3 SAC and of the fast SAC with the paper's settings, measured interleaved.

Peer measured in the same process: Stable-Baselines3 SAC (``model.learn``, networks 3 x 256 ELU,
batch 256, one gradient step per env step). Ours: :class:`FastSACTrainer` in fp32 and bf16
autocast, with one run and with E runs in lockstep. Each configuration first runs past its
warm-up (``--warmup`` random steps, then a few updates); then the configurations take turns,
``--rounds`` times, so load from other jobs on the machine hits all of them alike. Reported:
median env steps/s per run; the ratio to SB3 as the median over rounds of each round's ratio
against the mean of the SB3 rates measured just before that round and just before the next (one
more SB3 measurement closes the last round), which follows the machine's drifting speed better
than a ratio of medians; and the implied hours per 500k-step seed and for a 9-run ablation (SB3:
9 runs one after another; ours: the E-run batch, repeated 9/E times).

Run: ``python benchmarks/fast_sac.py [--rounds 3 --steps 100 --batched-steps 30 --runs 9 --threads 1]``.

``--mode duel`` times SB3 against our main configurations (bf16 and fp32 one run, bf16 E runs) in
short alternating blocks, one ratio per pair of blocks, so the machine's drift (20-30 % within
minutes here) cancels within a pair: ``python benchmarks/fast_sac.py --mode duel --rounds 30
--sb3-steps 10 --steps 50 --batched-steps 5``.

``--mode learning`` instead trains SB3 SAC and ours on the same budget and seeds (vanilla
distribution; SB3 one seed after another, ours all seeds in lockstep, fp32 and with ``--bf16``
also bf16) and scores every ``--eval-freq`` steps on ``--episodes`` deterministic episodes
drawn from a generator seeded ``seed + 100000`` (the same episodes for both). Printed: each
curve, and per method the mean, spread and range over seeds of the final and best return.
Run: ``python benchmarks/fast_sac.py --mode learning [--total 8000 --learning-starts 1000
--net 64 64 --seeds 0 1 2 --bf16]``.

``--mode paired`` trains SB3 and ours on the *same* random streams (same initial weights, env
resets, warm-up actions, noise and replay indices) and prints, every ``--eval-freq`` steps, both
evaluation returns on the same episodes and the largest actor-weight difference: how far float
rounding alone carries two runs of one algorithm apart. Run: ``python benchmarks/fast_sac.py
--mode paired --total 20000 --learning-starts 2000 --eval-freq 2000 --net 256 256 256 --seeds 0``.

``--mode toggles`` times each switchable speed-up of the manual engine (the C Adam, the actor's C
output-layer backward, the AMX layers) against its absence in one bf16 run, alternating short blocks (paired
ratios), and the fixed cost of a step with 3 x 32 networks (batch 32: the AMX paths, little arithmetic): ``python benchmarks/fast_sac.py
--mode toggles --rounds 40 --steps 10``.

``--mode profile`` prints where one bf16 run's step time goes (cProfile shares by function):
``python benchmarks/fast_sac.py --mode profile --steps 200``.

``--mode kernels`` times the C output-layer kernels against the bmm path they replace, per
shape (which of the two the engine uses where), each AMX layer call against the ``torch.bmm`` +
C kernel pair it replaces (and ``torch.bmm``'s per-call floor), and compares the C Adam's weights with torch's
fused Adam's over 48 steps: ``python benchmarks/fast_sac.py --mode kernels``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import time
from pathlib import Path

import numpy as np


def _sb3_sac(env, learning_starts: int, net, seed: int, **kwargs):
    """SB3 SAC with the paper's settings (Adam 3e-4, gamma 0.99, tau 0.005, batch 256, automatic
    temperature, ELU nets of widths ``net``), orthogonally initialised as ``algo=sac``."""
    from stable_baselines3 import SAC

    from r2r_toolkit.controllers.networks import orthogonal_init, policy_kwargs

    model = SAC("MlpPolicy", env, learning_rate=3e-4, gamma=0.99, tau=0.005, batch_size=256,
                learning_starts=learning_starts, ent_coef="auto", seed=seed, device="cpu", verbose=0,
                policy_kwargs=policy_kwargs(list(net), "elu"), **kwargs)
    orthogonal_init(model.policy)
    return model


def _evaluate(act, line, rng, max_steps: int) -> float:
    """Mean return of ``act`` on ``line``'s episodes (``max_steps``: the line's own episode length)."""
    from r2r_toolkit.training.baselines import policy_returns

    assert max_steps == line.spec.max_steps
    return float(policy_returns(line, act, rng).mean())


def _speed_setup(args):
    """The SB3 model past its warm-up and a builder of our trainers past theirs (the paper's settings)."""
    import torch

    torch.set_num_threads(args.threads)

    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    ref = ReferenceDistribution()
    env = CentralisedR2REnv(reference=ref)
    model = _sb3_sac(env, args.warmup, [256] * 3, 0, buffer_size=100_000)
    model.learn(args.warmup + 20)

    cur = Curriculum("vanilla", (Phase(1.0, ref),))
    sched = Schedule(total_timesteps=10 ** 9, learning_starts=args.warmup, batch_size=256, buffer_size=100_000,
                     eval_freq=0, checkpoint_freq=0)

    def ours(E: int, bf16: bool, engine: str = "manual", elu_kernel: str = "auto", amx: str = "auto") -> FastSACTrainer:
        tr = FastSACTrainer([RunSpec(s, cur) for s in range(E)], PlantParams(), TaskSpec(), schedule=sched,
                            verbose=0, bf16=bf16, engine=engine, elu_kernel=elu_kernel, amx=amx)
        for _ in range(args.warmup + 5):
            tr.step()
        return tr

    return model, ours


def speed(args) -> None:
    """Env steps/s of SB3 and ours, interleaved."""
    model, ours = _speed_setup(args)

    def sb3_run(n: int) -> None:
        model.learn(n, reset_num_timesteps=False)

    configs = {"sb3": (1, args.steps, sb3_run)}
    # the manual engine (default: the C kernels where they build, AMX layers where the CPU has AMX) for
    # one run and E runs; for one run also the autograd engine, the manual engine with the eager ELU
    # and, in bf16, without the AMX layers (torch.bmm)
    variants = ((1, args.steps, "autograd", "auto", "auto"), (1, args.steps, "manual", "eager", "auto"),
                (1, args.steps, "manual", "auto", "off"),
                (1, args.steps, "manual", "auto", "auto"), (args.runs, args.batched_steps, "manual", "auto", "auto"))
    for E, n, engine, elu, amx in variants:
        for bf16 in ((True,) if amx == "off" else (False, True)):
            tr = ours(E, bf16, engine, elu, amx)
            tag = ("_autograd" if engine == "autograd" else "_eager_elu" if elu == "eager"
                   else "_no_amx" if amx == "off" else "")
            configs[f"fast_{'bf16' if bf16 else 'fp32'}_E{E}{tag}"] = (E, n, lambda k, tr=tr: [tr.step() for _ in range(k)])
    rates: dict[str, list[float]] = {k: [] for k in configs}

    def measure(key: str) -> None:
        _, n, fn = configs[key]
        t0 = time.perf_counter()
        fn(n)
        rates[key].append(n / (time.perf_counter() - t0))  # batched env steps/s = per-run steps/s

    for _ in range(args.rounds):
        for key in configs:
            measure(key)
    measure("sb3")  # closes the last round: each round's ratios use the SB3 rates on both sides of it
    sb3 = rates["sb3"]
    rows = []
    for key, (E, _, _) in configs.items():
        r = statistics.median(rates[key][:args.rounds])
        # the machine's speed drifts: a config's ratio in a round is against the mean of the SB3 rates
        # measured at the start of that round and of the next, and the median over rounds is reported
        paired = [x / ((sb3[i] + sb3[i + 1]) / 2) for i, x in enumerate(rates[key][:args.rounds])]
        ratio = statistics.median(paired)
        rows.append({"config": key, "runs": E, "steps_per_s_per_run": r, "steps_per_s_total": r * E,
                     "ratio_vs_sb3_per_run": ratio, "ratio_vs_sb3_total": ratio * E,
                     "hours_per_500k_seed": 500_000 / r / 3600,
                     "hours_9_run_ablation": 500_000 / r / 3600 * (9 / E if E > 1 else 9),
                     "rounds": [round(x, 2) for x in rates[key]],
                     "round_ratios": [round(x, 3) for x in paired]})
    print(f"{'config':24s} {'runs':>4s} {'steps/s/run':>11s} {'total':>8s} {'x SB3 run':>9s} "
          f"{'x SB3 tot':>9s} {'h/500k':>7s} {'h 9-run':>8s}")
    for r in rows:
        print(f"{r['config']:24s} {r['runs']:4d} {r['steps_per_s_per_run']:11.1f} {r['steps_per_s_total']:8.1f} "
              f"{r['ratio_vs_sb3_per_run']:9.2f} {r['ratio_vs_sb3_total']:9.2f} {r['hours_per_500k_seed']:7.2f} "
              f"{r['hours_9_run_ablation']:8.2f}")
    from r2r_toolkit.training.fast_sac import kernels

    built = kernels.load() is not None
    amx = built and kernels.load_amx() is not None
    print(f"fused C ELU kernel: {'built and used' if built else 'unavailable, eager ops used'}; "
          f"AMX layers: {'used' if amx else 'unavailable, torch.bmm used'}")
    print(json.dumps({"threads": args.threads, "fused_elu_kernel": built, "amx": amx, "rows": rows}))


def duel(args) -> None:
    """SB3 against our main configurations in short alternating blocks (per-pair ratios).

    Each pair is one block of ``--sb3-steps`` SB3 env steps and, right after it (or right before:
    the order flips every pair), one block of about as much wall time of ours, so both see the same
    machine speed; the median of the ``--rounds`` pair ratios and their quartiles are printed.
    """
    model, ours = _speed_setup(args)
    configs = {"fast_bf16_E1": (ours(1, True), 1, args.steps), "fast_fp32_E1": (ours(1, False), 1, args.steps // 2),
               f"fast_bf16_E{args.runs}": (ours(args.runs, True), args.runs, args.batched_steps)}

    def block(fn, n: int) -> float:
        t0 = time.perf_counter()
        fn(n)
        return n / (time.perf_counter() - t0)

    sb3 = lambda n: model.learn(n, reset_num_timesteps=False)  # noqa: E731
    ratios: dict = {k: [] for k in configs}
    rates: dict = {k: [] for k in configs}
    sb3_rates = []
    for i in range(args.rounds):
        for key, (tr, _, n) in configs.items():
            step = lambda k, tr=tr: [tr.step() for _ in range(k)]  # noqa: E731
            if i % 2 == 0:
                r_sb3, r_ours = block(sb3, args.sb3_steps), block(step, n)
            else:
                r_ours, r_sb3 = block(step, n), block(sb3, args.sb3_steps)
            sb3_rates.append(r_sb3)
            rates[key].append(r_ours)
            ratios[key].append(r_ours / r_sb3)  # per-run steps/s of ours over SB3's
    rows = []
    print(f"{'config':16s} {'runs':>4s} {'x SB3 run':>9s} {'quartiles':>13s} {'x SB3 tot':>9s} {'h/500k':>7s} {'h 9-run':>8s}")
    sb3_med = statistics.median(sb3_rates)
    for key, (_, E, _) in configs.items():
        q = statistics.quantiles(ratios[key], n=4)
        med = statistics.median(ratios[key])
        r = statistics.median(rates[key])
        row = {"config": key, "runs": E, "ratio_vs_sb3_per_run": med, "quartiles": [q[0], q[2]],
               "ratio_vs_sb3_total": med * E, "steps_per_s_per_run": r, "hours_per_500k_seed": 500_000 / r / 3600,
               "hours_9_run_ablation": 500_000 / r / 3600 * (9 / E if E > 1 else 9),
               "pair_ratios": [round(x, 3) for x in ratios[key]]}
        rows.append(row)
        print(f"{key:16s} {E:4d} {med:9.2f} {q[0]:6.2f}-{q[2]:<6.2f} {med * E:9.2f} {row['hours_per_500k_seed']:7.2f} "
              f"{row['hours_9_run_ablation']:8.2f}")
    print(f"sb3: median {sb3_med:.1f} steps/s over {len(sb3_rates)} blocks of {args.sb3_steps} "
          f"({500_000 / sb3_med / 3600:.2f} h per 500k seed, {9 * 500_000 / sb3_med / 3600:.1f} h for 9 runs)")
    print(json.dumps({"threads": args.threads, "sb3_steps_per_s": sb3_med, "rows": rows}))


def learning(args) -> None:
    """Learning curves of SB3 and ours on the same budget, seeds and evaluation episodes."""
    import torch

    torch.set_num_threads(args.threads)

    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import LineTask, ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    ref, plant, spec = ReferenceDistribution(), PlantParams(), TaskSpec()
    curves: dict[str, dict[int, list[float]]] = {}
    times: dict[str, float] = {}

    import tempfile

    from r2r_toolkit.training.fast_sac.trainer import save_numpy_actor

    tmp = Path(tempfile.mkdtemp(prefix="fast_sac_learning_"))
    models: dict[str, dict[int, tuple[str, Path]]] = {} if args.no_sb3 else {"sb3": {}}
    t0 = time.perf_counter()
    if not args.no_sb3:
        curves["sb3"] = {}
    for seed in [] if args.no_sb3 else args.seeds:
        env = CentralisedR2REnv(reference=ref)
        model = _sb3_sac(env, args.learning_starts, args.net, seed)
        line = LineTask(plant, spec, ref, n_envs=args.episodes)
        rng = np.random.default_rng(seed + 100_000)
        curve = []
        while model.num_timesteps < args.total:
            model.learn(args.eval_freq, reset_num_timesteps=False)
            curve.append(_evaluate(lambda o, m=model: m.predict(o, deterministic=True)[0], line, rng, spec.max_steps))
        curves["sb3"][seed] = curve
        model.save(tmp / f"sb3_s{seed}.zip")
        models["sb3"][seed] = ("sac", tmp / f"sb3_s{seed}.zip")
    if not args.no_sb3:
        times["sb3"] = time.perf_counter() - t0

    cur = Curriculum("vanilla", (Phase(1.0, ref),))
    sched = Schedule(total_timesteps=args.total, learning_starts=args.learning_starts, batch_size=256,
                     eval_freq=args.eval_freq, n_eval_episodes=args.episodes, checkpoint_freq=0)
    for bf16 in ([True] if args.bf16_only else [False, True] if args.bf16 else [False]):
        key = ("fast_bf16" if bf16 else "fast_fp32") + (f"_{args.label}" if args.label else "")
        t0 = time.perf_counter()
        tr = FastSACTrainer([RunSpec(s, cur) for s in args.seeds], plant, spec, schedule=sched, verbose=0,
                            net_arch=tuple(args.net), bf16=bf16)
        tr.train()
        times[key] = time.perf_counter() - t0
        curves[key] = {s: [r["eval_mean_reward"] for r in tr.curves[e]] for e, s in enumerate(args.seeds)}
        models[key] = {s: ("numpy_policy", save_numpy_actor(tmp / f"{key}_s{s}.npz", tr.sac, e))
                       for e, s in enumerate(args.seeds)}

    steps = list(range(args.eval_freq, args.total + 1, args.eval_freq))
    print(f"eval at steps {steps}; nets {args.net}; seeds {args.seeds}")
    summary = {}
    for key, per_seed in curves.items():
        final = np.array([c[-1] for c in per_seed.values()])
        best = np.array([max(c) for c in per_seed.values()])
        summary[key] = {"final_mean": final.mean(), "final_std": final.std(), "final_min": final.min(),
                        "final_max": final.max(), "best_mean": best.mean(), "best_std": best.std(),
                        "wall_s": times[key], "curves": {str(s): c for s, c in per_seed.items()}}
        for s, c in per_seed.items():
            print(f"  {key:10s} seed {s}: " + " ".join(f"{x:9.3f}" for x in c))
        print(f"{key:10s} final {final.mean():.3f} +- {final.std():.3f} [{final.min():.3f}, {final.max():.3f}]  "
              f"best {best.mean():.3f} +- {best.std():.3f}  wall {times[key]:.0f} s")
    # the final models of every seed on both test cases, through the evaluation harness
    print("final models on the test cases (mean +- std over seeds of each seed's 10-episode mean):")
    for key, per_seed in models.items():
        scores = {case: {m: [] for m in CASE_METRICS[case]} for case in CASE_METRICS}
        for _seed, (controller, path) in per_seed.items():
            for case, metrics in CASE_METRICS.items():
                summ = _case_summary(case, controller, path)
                for m in metrics:
                    scores[case][m].append(summ[m]["mean"])
        summary[key]["cases"] = scores
        print(f"  {key:10s} " + "  ".join(f"{case} {m} {_mean_std(v)}" for case, ms in scores.items()
                                          for m, v in ms.items()))
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(summary))


def paired(args) -> None:
    """SB3 and ours trained on the same random streams: how far apart rounding alone takes them.

    Per seed: SB3 SAC and one run of ours start from the same weights and are fed the same
    env resets, warm-up actions, policy noise and replay indices (:class:`SB3Streams`), in
    chunks of ``--eval-freq`` steps; after each chunk both are scored on the same episodes and
    the largest difference between their actor weights is printed. Without rounding the two
    would be one run; what separates them is float summation order, amplified by training.
    """
    import torch

    torch.set_num_threads(args.threads)

    from r2r_toolkit.envs.centralised import CentralisedR2REnv
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import LineTask, ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.sac import BatchedSAC
    from r2r_toolkit.training.fast_sac.sb3_bridge import SB3Streams, copy_from_sb3
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    ref, plant, spec = ReferenceDistribution(), PlantParams(), TaskSpec()
    cur = Curriculum("vanilla", (Phase(1.0, ref),))
    result = {}
    for seed in args.seeds:
        model = _sb3_sac(CentralisedR2REnv(reference=ref), args.learning_starts, args.net, seed)
        sched = Schedule(total_timesteps=args.total, learning_starts=args.learning_starts, batch_size=256,
                         eval_freq=0, checkpoint_freq=0)
        tr = FastSACTrainer([RunSpec(seed, cur)], plant, spec, schedule=sched, verbose=0, net_arch=tuple(args.net),
                            bf16=args.bf16)
        copy_from_sb3(model, tr.sac)
        SB3Streams(model, tr, seed)
        line = LineTask(plant, spec, ref, n_envs=args.episodes)
        rows = []
        while tr.t < args.total:
            model.learn(args.eval_freq, reset_num_timesteps=False)
            while tr.t < model.num_timesteps:
                tr.step()
            ref_sac = BatchedSAC(1, tr.sac.hp)
            copy_from_sb3(model, ref_sac)
            gap = max((a - b).abs().max().item() for a, b in zip(tr.sac.actor.parameters(),
                                                                 ref_sac.actor.parameters(), strict=True))
            sb3_ret = _evaluate(lambda o, m=model: m.predict(o, deterministic=True)[0], line,
                                np.random.default_rng(seed + 100_000 + tr.t), spec.max_steps)
            ours_ret = _evaluate(lambda o, s=tr.sac: s.act(torch.from_numpy(o.astype(np.float32))[None])[0].numpy(),
                                 line, np.random.default_rng(seed + 100_000 + tr.t), spec.max_steps)
            rows.append({"timesteps": tr.t, "sb3": sb3_ret, "ours": ours_ret, "actor_max_abs_diff": gap})
            print(f"seed {seed} step {tr.t:6d}: eval SB3 {sb3_ret:10.3f}  ours {ours_ret:10.3f}  "
                  f"max |actor weight difference| {gap:.2e}", flush=True)
        result[str(seed)] = rows
    print(json.dumps({"net": args.net, "bf16": args.bf16, "learning_starts": args.learning_starts, "runs": result}))


def toggles(args) -> None:
    """Each switchable speed-up of the manual engine against its absence, in one bf16 run.

    One trainer per run count; blocks of ``--steps`` env steps alternate between the two settings
    of one switch (``--rounds`` pairs, the order flipped every pair), and the median of the
    paired time ratios is printed with its quartiles, so the machine's drift cancels. Also the
    fixed cost of a step: a 3 x 32 network with batch 32 (the shapes the AMX layers take), where the arithmetic nearly vanishes.
    """
    import torch

    torch.set_num_threads(args.threads)
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.engine import DirectFusedAdam, KernelAdam
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    cur = Curriculum("vanilla", (Phase(1.0, ReferenceDistribution()),))

    def trainer(net=(256, 256, 256), batch=256) -> FastSACTrainer:
        sched = Schedule(total_timesteps=10 ** 9, learning_starts=args.warmup, batch_size=batch,
                         buffer_size=100_000, eval_freq=0, checkpoint_freq=0)
        tr = FastSACTrainer([RunSpec(0, cur)], PlantParams(), TaskSpec(), schedule=sched, verbose=0, bf16=True,
                            net_arch=net)
        for _ in range(args.warmup + 5):
            tr.step()
        return tr

    def paired_blocks(tr, off, on) -> dict:
        t_off, t_on, ratios = [], [], []
        for i in range(args.rounds):
            for setting, acc in ((off, t_off), (on, t_on)) if i % 2 == 0 else ((on, t_on), (off, t_off)):
                setting()
                tr.step()
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    tr.step()
                acc.append((time.perf_counter() - t0) / args.steps * 1e3)
            ratios.append(t_on[-1] / t_off[-1])
        q = statistics.quantiles(ratios, n=4)
        return {"ms_off": statistics.median(t_off), "ms_on": statistics.median(t_on),
                "time_ratio_on_off": statistics.median(ratios), "quartiles": [q[0], q[2]]}

    tr = trainer()
    sac = tr.sac
    if not isinstance(sac._critic_step, KernelAdam):
        raise SystemExit("toggles: the C kernels are not built (no C compiler?)")
    w_actor, w_critic = sac._w["actor"], sac._w["critic"]
    kernel_steps = (sac._critic_step, sac._actor_step)
    direct_steps = (DirectFusedAdam(sac.critic_opt), DirectFusedAdam(sac.actor_opt))

    def adam(kernel: bool):
        def set_() -> None:
            for st in kernel_steps:  # the C Adam counts steps itself: hand over the count, or re-read it
                st.sync() if not kernel else st.invalidate()
            sac._critic_step, sac._actor_step = kernel_steps if kernel else direct_steps
            w_critic.bf16_weight_grads = w_actor.bf16_weight_grads = kernel
        return set_

    def actor_out(c: bool):
        def set_() -> None:
            w_actor.narrow_out_backward = c
        return set_

    amx_state = {name: (w.amx_lib, w.amx_layers, w.wv, w.wtv) for name, w in sac._w.items()}

    def amx(on: bool):
        def set_() -> None:
            for name, w in sac._w.items():
                lib, layers, wv, wtv = amx_state[name]
                w.amx_lib, w.amx_layers, w.wv, w.wtv = (lib, layers, wv, wtv) if on else (None, [], {}, {})
                if on:
                    w.pack()  # the weights moved while the AMX layers were off
        return set_

    results = {
        "C Adam (bf16 gradients read, copies written) vs torch fused Adam + casts": paired_blocks(tr, adam(False), adam(True)),
        "actor output layer backward in C vs bmm": paired_blocks(tr, actor_out(False), actor_out(True)),
    }
    if any(lib is not None for lib, *_ in amx_state.values()):
        results["AMX layers vs torch.bmm (+ C ELU passes)"] = paired_blocks(tr, amx(False), amx(True))
    adam(True)()
    actor_out(True)()
    amx(True)()
    for name, r in results.items():
        print(f"{name:72s} {r['ms_off']:6.2f} -> {r['ms_on']:6.2f} ms/step, time ratio {r['time_ratio_on_off']:.3f} "
              f"(quartiles {r['quartiles'][0]:.3f}-{r['quartiles'][1]:.3f})")
    tiny = trainer(net=(32, 32, 32), batch=32)
    fixed = {}
    for what, fn in (("update", tiny._update), ("env_step", tiny.env_step)):
        t0 = time.perf_counter()
        for _ in range(300):
            fn()
        fixed[what] = (time.perf_counter() - t0) / 300 * 1e3
    print(f"fixed cost (3 x 32 nets, batch 32, bf16): update {fixed['update']:.3f} ms, env step {fixed['env_step']:.3f} ms")
    print(json.dumps({"toggles": results, "fixed_ms": fixed}))


def _mean_std(values: list) -> str:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return f"{v.mean():.4g} +- {v.std():.2g} (n={v.size})" if v.size else "n/a (no finite value)"


CASE_METRICS = {"nominal": ("episode_reward", "tension_mae"), "step": ("episode_reward", "step_mae", "rise_time")}


def _case_summary(case: str, controller: str, path: Path) -> dict:
    """Harness summary of one saved policy on ``case`` (as ``r2r eval case=... controller=...``)."""
    from r2r_toolkit.config import compose
    from r2r_toolkit.evaluation import evaluate

    cfg = compose("eval", [f"case={case}", f"controller={controller}", f"checkpoint={path}"])
    ev = evaluate(cfg)
    return next(iter(ev.summary.values()))


PROFILE_GROUPS = (  # (label, substrings of cProfile function names); the first match counts
    ("AMX: hidden-layer forward + bias + ELU", ("amx_linear_elu",)),
    ("AMX: input gradient + ELU backward", ("amx_linear_t_elu_bwd",)),
    ("AMX: weight gradient", ("amx_weight_grad",)),
    ("AMX: output layer, first-layer input gradient", ("amx_linear_out", "amx_linear_t")),
    ("AMX: weight packing", ("amx_pack",)),
    ("bmm / baddbmm (matmuls)", ("torch.bmm", "torch.baddbmm")),
    ("C kernel: bias + ELU", ("bias_elu_",)),
    ("C kernels: narrow output layers", ("dense_forward", "dense_elu_backward")),
    ("C kernel: casts", ("copy_cast_",)),
    ("C kernel: ELU backward", ("elu_backward",)),
    ("C kernels: inputs, head, target, losses", ("squashed_gaussian", "critic_input", "actor_input",
                                                "sac_target", "loss_grad")),
    ("C kernel: Polyak + bf16 copy (inside the critics' Adam once it runs)", ("polyak_",)),
    ("Adam (C kernel + bf16 copies, + the targets' Polyak step)", ("kernels.py:step", "_fused_adam_", "fused_adam", "_foreach_add_")),
    ("env step (numpy line, numpy calls)", ("line_task.py", "reward.py", "observation.py", "numpy")),
)


def _output_layer_cases(torch, kernels, lib, G: int, R: int, N: int) -> dict:
    """Closures timing one output layer (256 -> N) forward and backward, C kernel and bmm path."""
    gen = torch.Generator().manual_seed(0)
    h = torch.nn.functional.elu(torch.randn(G, R, 256, generator=gen)).bfloat16()
    w, b = torch.randn(G, 256, N, generator=gen), torch.randn(G, 1, N, generator=gen)
    wb, bb, go = w.bfloat16(), b.bfloat16(), torch.randn(G, R, N, generator=gen)
    grads = (torch.empty(G, 256, N), torch.empty(G, 1, N), torch.empty(G, 1, 256))

    def bmm_backward():
        g = go.bfloat16()
        torch.bmm(h.transpose(1, 2), g).float()
        g.sum(1, keepdim=True, dtype=torch.float32)
        kernels.elu_backward_(lib, torch.bmm(g, wb.transpose(1, 2)), h)

    return {"fwd C": lambda: kernels.dense_forward(lib, h, w, b),
            "fwd bmm": lambda: torch.baddbmm(bb, h, wb).float(),
            "bwd C": lambda: kernels.dense_elu_backward(lib, h, w, go, grads),
            "bwd bmm": bmm_backward}


def kernels_bench(args) -> None:
    """The C output-layer kernels against the bmm path they replace, per shape, interleaved."""
    import torch

    torch.set_num_threads(args.threads)
    from r2r_toolkit.training.fast_sac import kernels

    lib = kernels.load(required=True)

    def per_call(f, n: int = 50) -> float:
        f()
        t = time.perf_counter()
        for _ in range(n):
            f()
        return (time.perf_counter() - t) / n * 1e6

    print("output layer (G groups, R rows, 256 -> N), bf16 hidden: microseconds per call, median of rounds")
    print(f"{'G':>3} {'R':>4} {'N':>2}  {'fwd C':>7} {'fwd bmm':>8} {'bmm/C':>6}  {'bwd C':>7} {'bwd bmm':>8} {'bmm/C':>6}")
    rows = []
    for G, R, N in ((2, 256, 1), (18, 256, 1), (1, 512, 6), (9, 512, 6), (1, 256, 6), (9, 256, 6)):
        cases = _output_layer_cases(torch, kernels, lib, G, R, N)
        times: dict = {k: [] for k in cases}
        for _ in range(args.rounds):
            for k, f in cases.items():
                times[k].append(per_call(f))
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"{G:>3} {R:>4} {N:>2}  {med['fwd C']:7.1f} {med['fwd bmm']:8.1f} {med['fwd bmm'] / med['fwd C']:6.2f}"
              f"  {med['bwd C']:7.1f} {med['bwd bmm']:8.1f} {med['bwd bmm'] / med['bwd C']:6.2f}")
        rows.append({"G": G, "R": R, "N": N, **{k.replace(" ", "_"): v for k, v in med.items()}})
    amx = _amx_against_bmm(torch, kernels, lib, args.rounds, per_call)
    adam = _adam_against_torch(torch, kernels, lib)
    print(f"C Adam against torch.optim.Adam(fused=True), {adam['steps']} steps on {adam['numel']} weights "
          f"(gradients over 10 decades): largest |difference| {adam['max_abs_diff']:.3g}, "
          f"identical values {100 * adam['identical_fraction']:.2f} %")
    print(json.dumps({"threads": args.threads, "rows": rows, "amx": amx, "adam": adam}))


def _amx_against_bmm(torch, kernels, lib, rounds: int, per_call) -> list:
    """Each AMX layer call against the torch.bmm (+ C kernel) pair it replaces, bf16, microseconds
    per call (median over rounds, interleaved), and torch.bmm on a 16 x 32 x 16 product (its
    per-call floor) and the C bias + ELU pass alone. Empty where the AMX kernels are unavailable."""
    amx = kernels.load_amx()
    if amx is None:
        print("AMX layers: unavailable here (torch.bmm is used)")
        return []
    bf, gen = torch.bfloat16, torch.Generator().manual_seed(0)

    def rnd(*shape, scale=1.0):
        return (torch.randn(*shape, generator=gen) * scale).to(bf)

    rows = []
    print("AMX layers against torch.bmm + C kernels (bf16, 256-wide): microseconds per call, median of rounds")
    def cases_for(G: int, R: int) -> dict:
        x, w, b = rnd(G, R, 256), rnd(G, 256, 256, scale=1 / 16), torch.randn(G, 1, 256, generator=gen) * 0.3
        g, h, gb = rnd(G, R, 256, scale=0.01), rnd(G, R, 256), torch.empty(G, 1, 256)
        wv, wtv = (torch.empty(G * kernels.amx_packed_size(256, 256), dtype=bf) for _ in range(2))
        kernels.amx_pack(amx, w, wv, wtv)
        gw, scratch = torch.empty(G, 256, 256, dtype=bf), torch.empty(kernels.amx_scratch_size(R, 256, 256), dtype=bf)
        return {
            "fwd AMX": lambda: kernels.amx_linear_elu(amx, x, wv, b),
            "fwd bmm+C": lambda: kernels.bias_elu_(lib, torch.bmm(x, w), b),
            "bias+ELU C on a copy": lambda: kernels.bias_elu_(lib, x.clone(), b),
            "bmm alone": lambda: torch.bmm(x, w),
            "dX AMX": lambda: kernels.amx_linear_t_elu_bwd(amx, g, wtv, h, gb),
            "dX bmm+C": lambda: kernels.elu_backward_(lib, torch.bmm(g, w.transpose(1, 2)), h, out=gb),
            "dW AMX": lambda: kernels.amx_weight_grad(amx, x, g, gw, scratch),
            "dW bmm": lambda: torch.bmm(x.transpose(1, 2), g, out=gw),
        }

    for G, R in ((1, 512), (2, 256)):
        cases = cases_for(G, R)
        times: dict = {k: [] for k in cases}
        for _ in range(rounds):
            for k, f in cases.items():
                times[k].append(per_call(f))
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"  G={G} R={R}: " + ", ".join(f"{k} {v:.1f}" for k, v in med.items()))
        rows.append({"G": G, "R": R, **med})
    a, c = rnd(1, 16, 32), rnd(1, 32, 16)
    floor = statistics.median([per_call(lambda: torch.bmm(a, c), 200) for _ in range(rounds)])
    print(f"  torch.bmm of a 16 x 32 x 16 bf16 product (its per-call floor): {floor:.1f}")
    rows.append({"bmm_16x32x16": floor})
    return rows


def _adam_against_torch(torch, kernels, lib, n: int = 100_000, steps: int = 48) -> dict:
    """Run the C Adam and torch's fused Adam side by side on the same gradients; compare the weights."""
    gen = torch.Generator().manual_seed(0)
    ref = torch.randn(n, generator=gen).requires_grad_(True)
    ours = ref.detach().clone()
    opt = torch.optim.Adam([ref], lr=3e-4, fused=True)
    m, v = torch.zeros(n), torch.zeros(n)
    step = kernels.AdamStep(lib, [ours], [m], [v], [None])
    scale = torch.logspace(-10, 0, n)
    for t in range(1, steps + 1):
        g = torch.randn(n, generator=gen) * scale
        ref.grad = g
        opt.step()
        step.step([g], 3e-4, 0.9, 0.999, 1e-8, t)
    diff = (ours - ref.detach()).abs()
    return {"steps": steps, "numel": n, "max_abs_diff": diff.max().item(),
            "identical_fraction": (diff == 0).float().mean().item()}


def profile(args) -> None:
    """Shares of one bf16 run's step time by function (cProfile ``tottime``), after the warm-up."""
    import cProfile
    import pstats

    import torch

    torch.set_num_threads(args.threads)
    from r2r_toolkit.plant import PlantParams
    from r2r_toolkit.task import ReferenceDistribution, TaskSpec
    from r2r_toolkit.training.curriculum import Curriculum, Phase
    from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule

    cur = Curriculum("vanilla", (Phase(1.0, ReferenceDistribution()),))
    sched = Schedule(total_timesteps=10 ** 9, learning_starts=args.warmup, batch_size=256, buffer_size=100_000,
                     eval_freq=0, checkpoint_freq=0)
    tr = FastSACTrainer([RunSpec(0, cur)], PlantParams(), TaskSpec(), schedule=sched, verbose=0, bf16=True)
    for _ in range(args.warmup + 20):
        tr.step()
    import resource

    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0 = time.perf_counter()
    for _ in range(args.steps):
        tr.step()
    plain_ms = (time.perf_counter() - t0) / args.steps * 1e3
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / args.steps
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(args.steps):
        tr.step()
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # tottime of every function: the whole profiled time
    shares = {label: 0.0 for label, _ in PROFILE_GROUPS}
    for (file, _, name), v in stats.items():
        key = f"{file}:{name}"
        for label, needles in PROFILE_GROUPS:
            if any(n in key for n in needles):
                shares[label] += v[2]
                break
    shares["Python and small tensor ops (the rest)"] = total - sum(shares.values())
    print(f"bf16, one run, {args.steps} steps: {plain_ms:.2f} ms per step without the profiler "
          f"({faults:.1f} minor page faults per step: the per-step tensors reuse freed memory), "
          f"{1e3 * total / args.steps:.2f} ms under cProfile")
    for label, t in shares.items():
        print(f"  {label:66s} {100 * t / total:5.1f} %")
    print(json.dumps({"ms_per_step": 1e3 * total / args.steps, "ms_per_step_unprofiled": plain_ms,
                      "minor_faults_per_step": faults, "shares": {k: v / total for k, v in shares.items()}}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("speed", "duel", "learning", "paired", "toggles", "profile", "kernels"),
                    default="speed")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100, help="speed: env steps per round, one-run configs")
    ap.add_argument("--batched-steps", type=int, default=30, help="speed: env steps per round, E-run configs")
    ap.add_argument("--sb3-steps", type=int, default=10, help="duel: SB3 env steps per block")
    ap.add_argument("--runs", type=int, default=9, help="speed: E for the lockstep configs")
    ap.add_argument("--warmup", type=int, default=1000, help="speed: random steps before updates start")
    ap.add_argument("--total", type=int, default=8000, help="learning: env steps per run")
    ap.add_argument("--learning-starts", type=int, default=1000, help="learning: random warm-up steps")
    ap.add_argument("--eval-freq", type=int, default=2000)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--net", type=int, nargs="+", default=[64, 64], help="learning: hidden widths")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--no-sb3", action="store_true",
                    help="learning: train ours only (pool with an earlier log's SB3 seeds by tools/learning_stats.py)")
    ap.add_argument("--bf16-only", action="store_true", help="learning: train ours in bf16 only")
    ap.add_argument("--label", default="", help="learning: suffix of our methods' names in the summary")
    ap.add_argument("--bf16", action="store_true",
                    help="learning: also train ours with bf16 autocast; paired: train ours in bf16")
    args = ap.parse_args()
    {"speed": speed, "duel": duel, "learning": learning, "paired": paired, "toggles": toggles, "profile": profile,
     "kernels": kernels_bench}[args.mode](args)


if __name__ == "__main__":
    main()
