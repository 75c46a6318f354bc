"""Single-observation inference latency of a trained SAC actor: SB3, torch, onnxruntime, numpy.

One observation (batch 1) at a time, as a controller on a PLC would run it; each path timed
``--reps`` times after a warm-up, median and p99 reported in microseconds, all in one run so the
ratios compare like with like (SB3 ``predict(deterministic=True)`` is the peer). The paper
reports < 0.1 ms per call on an Intel i9-13900H laptop CPU (its claim, not measured here).

Run: ``python benchmarks/inference_latency.py [--checkpoint <run dir|.zip>] [--reps 2000]``;
without a checkpoint a freshly initialised paper-size actor (3x256 ELU) is timed (the latency
does not depend on the weights).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def timeit(fn, obs: np.ndarray, reps: int) -> dict[str, float]:
    for _ in range(min(200, reps)):
        fn(obs)
    t = np.empty(reps)
    for i in range(reps):
        t0 = time.perf_counter()
        fn(obs)
        t[i] = time.perf_counter() - t0
    return {"median_us": float(np.median(t) * 1e6), "p99_us": float(np.percentile(t, 99) * 1e6)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--reps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    from r2r_toolkit.training.export import (
        NumpyActor,
        export_onnx,
        load_sac,
        numpy_weights,
        onnx_available,
        onnx_session,
        torch_actor,
    )

    if args.checkpoint:
        model = load_sac(args.checkpoint)
    else:
        from r2r_toolkit.config import compose
        from r2r_toolkit.training.sac import build_model, make_vec_env

        cfg = compose("train", ["algo=sac", "verbose=0"])
        model = build_model(cfg, make_vec_env(cfg, None), seed=0)
    obs = np.random.default_rng(0).uniform(-1, 1, model.observation_space.shape).astype(np.float32)
    actor = torch_actor(model)
    n_params = sum(p.numel() for p in actor.parameters())
    res = {}
    res["sb3_predict"] = timeit(lambda o: model.predict(o, deterministic=True), obs, args.reps)

    def torch_fn(o):
        with torch.inference_mode():
            return actor(torch.from_numpy(o).unsqueeze(0))

    res["torch_actor"] = timeit(torch_fn, obs, args.reps)
    if onnx_available():
        with tempfile.TemporaryDirectory() as tmp:
            sess = onnx_session(export_onnx(model, Path(tmp) / "actor.onnx"))
            batch = obs[None]
            res["onnxruntime"] = timeit(lambda o: sess.run(None, {"obs": batch}), obs, args.reps)
    np_actor = NumpyActor(numpy_weights(model))
    res["numpy"] = timeit(np_actor, obs, args.reps)
    peer = res["sb3_predict"]["median_us"]
    print(f"actor: {n_params} parameters, one observation of {obs.shape[0]} floats, torch threads {args.threads}")
    for name, r in res.items():
        print(f"{name:12s} median {r['median_us']:8.1f} us   p99 {r['p99_us']:8.1f} us   "
              f"({peer / r['median_us']:.1f}x faster than SB3 predict)")
    print("paper's claim: < 100 us per inference on an Intel i9-13900H laptop CPU")
    print(json.dumps({"actor_parameters": n_params, **res}))


if __name__ == "__main__":
    main()
