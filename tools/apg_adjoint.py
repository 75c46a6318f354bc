"""Where an ``algo=apg`` gradient explodes: each episode's adjoint through the iteration that blew up.

    python tools/apg_adjoint.py [--threshold 1e4] [--iterations 12] [--top 6] [train overrides]

Steps the trainer (as ``tools/apg_gradients.py`` does) until an iteration's gradient norm passes
``--threshold``, then replays that iteration's episodes (the same lines, references and noise, the
actor before its update) and propagates the gradient of the episodes' summed reward back through
time, step by step, with the actor in the loop. For the episodes whose adjoint (the gradient with
respect to the line's state, tensions per T_range and velocities per v_range) grows largest it
prints that growth, the episode's reference change, its share of actions at the clip (|a| = 1), its
line's factors, and the
spectral radius at the reference equilibrium of the tuned LQR's and lqr_reward's closed loops on
that line (below 1: a linear law near the optimum is stable there). Writes nothing.
"""

from __future__ import annotations

import argparse
import copy
import math

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threshold", type=float, default=1e4, help="gradient norm that stops the stepping")
    p.add_argument("--iterations", type=int, default=12, help="most iterations to step")
    p.add_argument("--top", type=int, default=6, help="episodes to print, largest adjoint first")
    p.add_argument("overrides", nargs="*", help="r2r train overrides (algo=apg is implied)")
    a = p.parse_args()
    import torch
    from apg_gradients import quiet_trainer  # this folder's tools
    from linear_gain import tuned_lqr_gain

    from r2r_toolkit.bounds.reward import reward_design
    from r2r_toolkit.task.mismatch import simulated_line
    from r2r_toolkit.training.apg.trainer import _map_state

    tr = quiet_trainer(a.overrides)
    found = None
    for i in range(a.iterations):
        before = (copy.deepcopy(tr.actor.state_dict()), copy.deepcopy(tr.env_rng.bit_generator.state), tr.it)
        s = tr.iteration()
        print(f"iteration {i}: train mean return {s['train_mean_return']:.2f}, gradient norm {s['grad_norm']:.4g}")
        if not math.isfinite(s["grad_norm"]) or s["grad_norm"] > a.threshold:
            found = before
            break
    if found is None:
        print(f"no gradient norm above {a.threshold:g} in {a.iterations} iterations")
        return
    # replay that iteration: the actor before its update, the same draws (lines first, then episodes)
    tr.actor.load_state_dict(found[0])
    tr.env_rng.bit_generator.state = found[1]
    tr.it = found[2]
    tr._set_phase()
    tr._draw_lines()
    scales = tr.line_scales
    line, actor, n, spec = tr.line, tr.actor, tr.n, tr.spec
    _map_state(line, torch.Tensor.detach)
    obs = line.reset(tr.env_rng)
    states, actions = [], []
    for _ in range(spec.max_steps):
        states.append(torch.cat([line.T, line.v, line.a_filt, line.a_prev_raw], -1).detach().clone())
        act = actor(obs)
        actions.append(act.detach())
        obs = line.step(act).obs
    B = line.num_envs
    scale = torch.tensor([spec.T_range] * n + [spec.v_range] * n + [1.0] * (2 * n), dtype=line.dtype)

    def step_map(x: torch.Tensor, k: int):
        line.T, line.v, line.a_filt, line.a_prev_raw = x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]
        line.k = torch.full((B,), k, dtype=torch.long)
        res = line.step(actor(line.observation()))
        return torch.cat([line.T, line.v, line.a_filt, line.a_prev_raw], -1), res.reward

    lam = torch.zeros(B, 4 * n, dtype=line.dtype)
    norms = []
    for k in reversed(range(spec.max_steps)):
        x = states[k].clone().requires_grad_(True)
        y, r = step_map(x, k)
        lam = torch.autograd.grad((y * lam).sum() + r.sum(), x)[0].detach()
        norms.append((lam / scale).norm(dim=-1))  # per unit of the scaled state
    G = torch.stack(norms[::-1]).numpy()  # (K, B), time forward
    at_clip = (torch.stack(actions).abs() >= 0.999).double().mean(dim=(0, 2)).numpy()  # share of (step, roller)
    spread = (line.T_ref.amax(1) - line.T_ref.amin(1)).amax(-1).numpy()
    T_ref = np.full(n, 30.0)
    order = np.argsort(-G.max(0))

    def radius(p, K) -> float:
        m = reward_design(p, spec, T_ref, 0.01)
        return float(max(abs(np.linalg.eigvals(m.A - m.B @ K))))

    opt = reward_design(tr.plant, spec, T_ref, 0.01)
    K_lqr = tuned_lqr_gain(tr.plant, spec, T_ref, opt.v_op)
    print(f"\nadjoint norms of the {B} episodes of that iteration, largest first (K = {spec.max_steps} steps):")
    print("episode  largest adjoint  at step  growth per step  actions at the clip  reference change [N]"
          "  line factors  rho(lqr)  rho(lqr_reward)")
    for b in list(order[:a.top]) + list(order[-2:]):
        g, peak = G[:, b], int(G[:, b].argmax())
        # the mean factor per step back from the episode's end to the peak
        growth = (g[peak] / max(g[-1], 1e-30)) ** (1.0 / max(spec.max_steps - 1 - peak, 1))
        p_b = simulated_line(tr.plant, scales[b]) if scales is not None else tr.plant
        fac = "design line" if scales is None else " ".join(f"{k}={np.round(v, 2).tolist()}" for k, v in scales[b].items())
        print(f"{b:>7}  {g[peak]:>15.4g}  {peak:>7}  {growth:>15.4f}  {at_clip[b]:>19.1%}  {spread[b]:>20.2f}"
              f"  {fac}  {radius(p_b, K_lqr):.3f}  {radius(p_b, opt.K):.3f}")


if __name__ == "__main__":
    main()
