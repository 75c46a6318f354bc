"""Render bounds as a text table (stdout) or a markdown table (docs/reproduction.md)."""

from __future__ import annotations

from typing import Mapping, Sequence


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "infeasible"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.4g}{unit}"


def bounds_table(result: Mapping) -> list[tuple[str, str, str]]:
    """Rows ``(quantity, bound, re-simulated)`` of one bounds result."""
    d = result["details"]
    rows = []
    lit = d["literal_total_torque"]
    rows.append(("literal torque = a u_scale can hold the case", _fmt(lit["feasible"]),
                 f"needs {max(lit['feedforward_torque_max']):.3f} N m > {lit['u_scale']:g}"
                 if not lit["feasible"] else "-"))
    if "noise_floor" in d:
        nf = d["noise_floor"]
        for m in ("tension_mae", "tension_rmse"):
            rows.append((f"{m} [N], causal, noise floor (T at hard limit)", _fmt(nf["at_hard_limit"][m]),
                         f"at reference: {nf['at_reference'][m]:.4g}"))
        for m in ("velocity_mae", "velocity_rmse"):
            rows.append((f"{m} [m/s], causal, noise floor", _fmt(nf[m]), "-"))
    if "reward" in d:
        rb = d["reward"]
        rows.append(("episode_reward, expected, upper bound (LQ optimum, linearised)", f"{rb['episode_reward']:.6f}",
                     f"stationary reward-weighted LQR: {rb['stationary_law_reward']:.6f}"))
    for label, e in d.get("rise", {}).items():
        rows.append((f"rise_time 10-90 % [s], {label}", _fmt(e.get("rise_time")),
                     _fmt(e.get("rise_time_resimulated"))))
        rows.append((f"time to 90 % and stay [s], {label}", _fmt(e.get("time_to_90")),
                     _fmt(e.get("time_to_90_resimulated"))))
    if result["metrics"].get("settling_time") is not None:
        rows.append(("settling_time [s] (any band < 10 % of the step), adjacent_free",
                     _fmt(result["metrics"]["settling_time"]), "= time to 90 % - dt"))
    for label, e in d.get("tracking", {}).items():
        for m in ("step_mae", "step_rmse", "tension_mae", "tension_rmse"):
            if m in e:
                rows.append((f"{m} [N], {label}", _fmt(e[m]), _fmt(e[m + "_resimulated"])))
    for e in d.get("tracking_front", []):
        sections = e["section_mae_resimulated"]
        note = "-" if sections is None else (
            f"{_fmt(e['tension_mae_resimulated'])} (sections {' / '.join(f'{x:.4g}' for x in sections)})")
        rows.append((f"tension_mae [N], causal, stepped section's MAE <= {e['step_mae_cap']:g} N",
                     _fmt(e["tension_mae"]), note))
    return rows


def render_text(result: Mapping) -> str:
    rows = [("quantity", "bound", "re-simulated / note")] + bounds_table(result)
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = [f"bounds: case {result['case']}, N = {result['n_sections']}, u_scale = {result['u_scale']:g} N m, "
             f"EMA beta = {result['ema_beta']:g} (the filter is part of every bound)"]
    for r in rows:
        lines.append("  ".join(c.ljust(w[i]) for i, c in enumerate(r)))
    return "\n".join(lines)


def render_markdown(results: Sequence[Mapping]) -> str:
    """One markdown table over several bounds results (one block per case)."""
    out = []
    for res in results:
        out.append(f"**case `{res['case']}`** (N = {res['n_sections']}, u_scale = {res['u_scale']:g} N m, "
                   f"beta = {res['ema_beta']:g}, noise std = {res['noise_std']:g})\n")
        out.append("| quantity | bound | re-simulated / note |")
        out.append("|---|---|---|")
        for q, b, r in bounds_table(res):
            out.append(f"| {q} | {b} | {r} |")
        out.append("")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m r2r_toolkit.bounds.report a/bounds.json b/bounds.json``: markdown to stdout."""
    import sys

    from r2r_toolkit.bounds.compute import load_bounds

    paths = list(sys.argv[1:] if argv is None else argv)
    print(render_markdown([load_bounds(p) for p in paths]))


if __name__ == "__main__":
    main()
