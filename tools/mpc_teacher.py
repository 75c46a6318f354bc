"""The absolute-error MPC as a teacher: its score on the learner's own objective, and distilled into the actor.

    python tools/mpc_teacher.py probe [--actor NPZ ...] [train overrides ...]
    python tools/mpc_teacher.py distill --out DIR [--rounds 3] [--episodes 24] [--case step] [train overrides ...]

``probe`` rolls out, on the APG run's fixed selection episodes (the final curriculum phase, the
stream ``seed + eval.seed``, the same for every controller), the feed-forward, the tuned LQR, the
absolute-error MPC of ``tools/abs_mpc.py`` and any saved actors, and prints for each the mean
return (the paper's reward), the selection objective and the training objective (the reward plus
the run's ``algo.tension_abs_*`` term), and the line MAE over the episodes. It asks which of two
things keeps the learner off the MPC's point (docs/apg.md, "The line MAE: a cost of its own"):
if the MPC scores better than the learner on the learner's own training objective, the learner's
optimisation is what falls short; if worse, its objective does not prefer that point.

``distill`` trains the run's actor (the APG actor, from the feed-forward, with the run's
architecture, linear path and output gain) to imitate the MPC by DAgger: round 0 rolls out the
MPC on ``--episodes`` training episodes of the final phase and records its actions; every later
round rolls out the actor and labels the states it visits with the MPC's actions (``--case``: on
that case's reference schedule, with the distillation's own noise, instead); after each round
the actor is fitted to all the labels so far (mean squared error on the clipped action, Adam). It
writes ``best_actor.npz`` and ``last_actor.npz`` (the same actor), so ``r2r eval controller=sac
checkpoint=DIR`` scores it and ``algo.init_actor=DIR/last_actor.npz`` fine-tunes it with APG. It
tells the policy class (can the actor represent the MPC?) from the optimisation (does APG find
it?). The MPC solves with cvxpy and Clarabel, about 10 ms a step: a probe, not a learner.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from abs_mpc import AbsErrorMPC  # noqa: E402


class BatchTeacher:
    """One absolute-error MPC acting on a batch of torch observations, one episode per row.

    Each row keeps its own first reference (the step weight's memory); the design models and the
    cvxpy problems are shared, cached per reference. ``record`` keeps the actions it gives.
    """

    def __init__(self, plant, spec, num_envs: int, weight: float, step_weight: float, quadratic: float,
                 deadband: float, horizon: int) -> None:
        from plan_track import tuned_lqr_weights

        self.mpc = AbsErrorMPC(plant, spec, weight, step_weight, quadratic, deadband, horizon=horizon,
                               **tuned_lqr_weights())
        self.mpc.reset()
        self.num_envs = num_envs
        self.first: list = [None] * num_envs
        self.history: list[torch.Tensor] = []  # the actions given since new_episodes
        self.steps = 0

    def new_episodes(self) -> None:
        self.first, self.history = [None] * self.num_envs, []

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.detach().cpu().numpy().astype(np.float32)
        out = np.empty((x.shape[0], self.mpc.n))
        for b in range(x.shape[0]):
            self.mpc.first_ref = self.first[b]
            out[b] = self.mpc.act(x[b])
            self.first[b] = self.mpc.first_ref
        self.steps += x.shape[0]
        y = torch.as_tensor(out, dtype=obs.dtype)
        self.history.append(y)
        return y


class NumpyBatch:
    """A numpy controller (the tuned LQR) acting row by row on torch observations."""

    def __init__(self, ctrl) -> None:
        self.ctrl = ctrl

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.detach().cpu().numpy().astype(np.float32)
        return torch.as_tensor(np.stack([self.ctrl.act(o) for o in x]), dtype=obs.dtype)


class Recorder:
    """Wraps an actor: records every observation it sees in a rollout, and its line's absolute tension
    errors [N] as the metrics count them: the state each step reached against that step's reference
    (``abs_err[k]`` is step k - 1's; ``abs_err[0]``, the initial state, is not an error of any step)."""

    def __init__(self, actor, line) -> None:
        self.actor, self.line = actor, line
        self.obs: list[torch.Tensor] = []
        self.abs_err: list[torch.Tensor] = []

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        self.obs.append(obs.detach().clone())
        k = (self.line.k - 1).clamp(min=0, max=self.line.spec.max_steps - 1)  # the step that led here
        rows = torch.arange(self.line.num_envs)
        self.abs_err.append((self.line.T - self.line.T_ref[rows, k]).abs().detach())
        return self.actor(obs)


def _trainer(overrides: list[str]):
    from r2r_toolkit.config import compose
    from r2r_toolkit.training.apg.run import trainer_from_cfg

    cfg = compose("train", overrides)
    if str(cfg.algo.name) != "apg":
        raise SystemExit(f"algo={cfg.algo.name}: mpc_teacher works on algo=apg runs")
    return cfg, trainer_from_cfg(cfg, None)


def _teacher(tr, num_envs: int, a) -> BatchTeacher:
    return BatchTeacher(tr.plant, tr.spec, num_envs, a.weight, a.step_weight, a.quadratic, a.deadband, a.horizon)


def probe(a, overrides: list[str]) -> None:
    from plan_track import tuned_lqr

    from r2r_toolkit.training.apg.trainer import episode_objective

    cfg, tr = _trainer(overrides)
    line = tr.selection
    zero = lambda obs: torch.zeros(obs.shape[0], tr.n, dtype=obs.dtype)  # noqa: E731
    actors = {"feedforward": zero, "lqr": NumpyBatch(tuned_lqr(cfg, tr.plant, tr.spec))}
    for path in a.actor:
        from r2r_toolkit.controllers.numpy_actor import NumpyActor

        act = NumpyActor.load(path)
        actors[Path(path).parent.name + "/" + Path(path).name] = (
            lambda obs, act=act: torch.as_tensor(np.asarray(act(obs.detach().numpy().astype(np.float32))),
                                                 dtype=obs.dtype).reshape(obs.shape[0], -1))
    actors["mpc_abs"] = _teacher(tr, line.num_envs, a)
    s = tr.s
    print(f"selection episodes: {line.num_envs} of the final phase (seed {s.seed} + eval.seed {s.eval_seed}); "
          f"training term: tension_abs_weight {s.tension_abs_weight:g}, deadband {s.tension_abs_deadband:g} N, "
          f"step weight {s.tension_abs_step_weight:g}; objective {s.objective}")
    print("| controller | mean return | selection objective | training objective (with a step / without) | "
          "line MAE (N) | line MAE, episodes with a step (N) |")
    print("|---|---|---|---|---|---|")
    for name, act in actors.items():
        t0 = time.perf_counter()
        with torch.no_grad():
            if isinstance(act, BatchTeacher):
                act.new_episodes()
            rec = Recorder(act, line)
            plain = tr.rollout(line, tr.selection_rng(), actor=rec)
            actions = [act_k for act_k in _replay(rec, act)]
            trained = tr.rollout(line, tr.selection_rng(), actor=_Replay(actions), training=True)
        err = torch.stack(rec.abs_err[1:]).mean(dim=(0, 2))  # (B,), every step but the last
        stepped = (line.T_ref.amax(1) - line.T_ref.amin(1) > 1e-9).any(1)
        obj = lambda r: float(episode_objective(r, tr.spec, s.objective, tr.log_cost_offset(s.iterations - 1))) if r.numel() else float("nan")  # noqa: E731
        print(f"| {name} | {float(plain.mean()):.4f} | {obj(plain):.5f} | {obj(trained):.5f} "
              f"({obj(trained[stepped]):.5f} / {obj(trained[~stepped]):.5f}) | {float(err.mean()):.5f} | "
              f"{float(err[stepped].mean()) if bool(stepped.any()) else float('nan'):.5f} |", flush=True)
        if isinstance(act, BatchTeacher):
            print(f"({name}: {time.perf_counter() - t0:.0f} s)", flush=True)


def _replay(rec: Recorder, act) -> list[torch.Tensor]:
    """The actions ``act`` gave at the recorded observations (deterministic: recomputed, or the MPC's own)."""
    if isinstance(act, BatchTeacher):
        return list(act.history)
    return [act(o) for o in rec.obs]


class _Replay:
    """Plays back a recorded sequence of actions (the same episodes, so the same trajectory)."""

    def __init__(self, actions: list[torch.Tensor]) -> None:
        self.actions, self.k = actions, 0

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        a = self.actions[self.k]
        self.k += 1
        return a


def distill(a, overrides: list[str]) -> None:
    from r2r_toolkit.training.checkpoint import atomic_write_json

    cfg, tr = _trainer(overrides)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tr.out = out
    from r2r_toolkit.envs.torch_line import TorchLineTask

    reference = tr.curriculum.phases[-1].reference
    if a.case:  # a test case's reference schedule (its line and noise seeds are not used)
        from r2r_toolkit.config import compose, reference_from_cfg

        reference = reference_from_cfg(compose("eval", [f"case={a.case}"]).case.reference, tr.plant, tr.spec)
    line = TorchLineTask(tr.plant, tr.spec, reference, num_envs=a.episodes)
    teacher = _teacher(tr, a.episodes, a)
    rng = np.random.default_rng(int(cfg.seed) + 7919)  # the distillation episodes' own stream
    X: list[torch.Tensor] = []
    Y: list[torch.Tensor] = []
    opt = torch.optim.Adam(tr.actor.parameters(), lr=a.lr)
    gen = torch.Generator().manual_seed(int(cfg.seed))
    log = []
    for r in range(a.rounds + 1):
        t0 = time.perf_counter()
        teacher.new_episodes()
        labels: list[torch.Tensor] = []

        def student(obs, r=r, labels=labels):
            y = teacher(obs)
            labels.append(y)
            if r == 0:
                return y
            with torch.no_grad():
                return tr.actor(obs.to(torch.float32)).to(obs.dtype)

        rec = Recorder(student, line)
        with torch.no_grad():
            ret = tr.rollout(line, rng, actor=rec)
        X.append(torch.cat(rec.obs).to(torch.float32))
        Y.append(torch.cat(labels).to(torch.float32))
        err = torch.stack(rec.abs_err[1:]).mean()
        x, y = torch.cat(X), torch.cat(Y)
        for _ in range(a.epochs):
            perm = torch.randperm(x.shape[0], generator=gen)
            for i in range(0, x.shape[0], a.batch):
                idx = perm[i:i + a.batch]
                loss = torch.nn.functional.mse_loss(tr.actor(x[idx]), y[idx])
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
        with torch.no_grad():
            fit = float(torch.nn.functional.mse_loss(tr.actor(x), y))
        row = {"round": r, "rolled_out": "mpc" if r == 0 else "actor", "mean_return": float(ret.mean()),
               "line_mae": float(err), "samples": int(x.shape[0]), "fit_mse": fit,
               "wall_s": time.perf_counter() - t0}
        log.append(row)
        print(json.dumps(row), flush=True)
    tr.save_actor("best_actor.npz")
    tr.save_actor("last_actor.npz")
    atomic_write_json(out / "distill.json", {"args": vars(a), "overrides": overrides, "rounds": log})
    from omegaconf import OmegaConf

    from r2r_toolkit.training.checkpoint import atomic_write_text

    atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    print(f"wrote {out}/last_actor.npz")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("probe", "distill"))
    p.add_argument("--horizon", type=int, default=50, help="the MPC's horizon [steps] (default 50)")
    p.add_argument("--weight", type=float, default=10.0, help="the MPC's w, per N a step (default 10)")
    p.add_argument("--step-weight", type=float, default=1.05, help="the MPC's s (default 1.05)")
    p.add_argument("--quadratic", type=float, default=0.0, help="the MPC's q (default 0)")
    p.add_argument("--deadband", type=float, default=0.0, help="the MPC's d [N] (default 0)")
    p.add_argument("--actor", action="append", default=[], help="probe: a saved actor (.npz) to score too")
    p.add_argument("--out", help="distill: the folder to write the actor into")
    p.add_argument("--rounds", type=int, default=3, help="distill: DAgger rounds after the MPC's own (default 3)")
    p.add_argument("--episodes", type=int, default=24, help="distill: episodes a round (default 24)")
    p.add_argument("--case", help="distill: episodes on this case's reference schedule, not the curriculum's")
    p.add_argument("--epochs", type=int, default=30, help="distill: passes over the labels after a round")
    p.add_argument("--batch", type=int, default=1024, help="distill: minibatch size")
    p.add_argument("--lr", type=float, default=1e-3, help="distill: Adam's step size")
    p.add_argument("overrides", nargs="*", help="r2r train overrides (seed, algo.*)")
    a = p.parse_intermixed_args(argv)
    torch.set_num_threads(1)
    if a.command == "probe":
        probe(a, a.overrides)
    else:
        if not a.out:
            p.error("distill needs --out")
        distill(a, a.overrides)


if __name__ == "__main__":
    main()
