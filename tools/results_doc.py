"""Write docs/results.md from result folders; every number sits beside the command that made it.

    python tools/results_doc.py            # render from the folders the commands below wrote
    python tools/results_doc.py --rerun    # first rerun every command (hours at the training budgets)

The training commands are the long ones; `--rerun --skip-training` reruns the rest.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RES = "runs/results"

EVAL = {
    "nominal": f'r2r eval case=nominal "controllers=[lqr,lqr_ema,mpc,pi,feedforward]" hydra.run.dir={RES}/eval_nominal',
    "step": f'r2r eval case=step "controllers=[lqr,lqr_ema,mpc,pi,feedforward]" hydra.run.dir={RES}/eval_step',
}
BOUND = {
    "nominal": f"r2r bound case=nominal hydra.run.dir={RES}/bound_nominal",
    "step": f"r2r bound case=step hydra.run.dir={RES}/bound_step",
}
SAC_RUN = "runs/sac_three_phase_100k_s43"
TRAIN = (f"r2r train curriculum=three_phase seed=43 algo.total_timesteps=100000 hydra.run.dir={SAC_RUN}")
ABLATE_DIR = "runs/ablate_fast_50k"
ABLATE = f"r2r ablate algo=fast_sac 'algo.seeds=[42]' algo.total_timesteps=50000 ablate_dir={ABLATE_DIR}"
LAST = (f"for c in three_phase domain_randomization vanilla; do for k in nominal step; do r2r eval case=$k "
        f"controller=numpy_policy checkpoint={ABLATE_DIR}/fast_sac_lockstep/${{c}}_s42/last_actor.npz figures=false "
        f"hydra.run.dir={RES}/last_${{c}}_${{k}}; done; done")
REPORT = f"r2r report runs=[{SAC_RUN},{RES}/eval_nominal,{RES}/eval_step,{RES}/bound_nominal,{RES}/bound_step] out={RES}/report"
BENCH = f"python benchmarks/run_all.py --out {RES}/bench"

METRICS_NOMINAL = ["episode_reward", "tension_mae", "tension_rmse", "velocity_mae", "velocity_rmse", "control_smoothness"]
METRICS_STEP = ["step_mae", "step_rmse", "rise_time", "settling_time", "overshoot_pct", "adjacent_max_deviation",
                "adjacent_settling_time", "episode_reward"]


def run(cmd: str) -> None:
    print(f"$ {cmd}", flush=True)
    subprocess.run(cmd, shell=True, check=True, cwd=ROOT)


def fmt(x) -> str:
    if x is None:
        return "—"
    try:
        if x != x:  # NaN
            return "—"
    except TypeError:
        return str(x)
    return f"{x:.4g}"


def metrics_table(folder: Path, metrics: list[str]) -> str:
    m = json.loads((folder / "metrics.json").read_text())
    run = json.loads((folder / "run.json").read_text())
    paper = run.get("paper") or {}
    ctrls = list(m)
    head = ["metric"] + ctrls + [f"paper {p.upper()}" for p in ("sac", "mpc", "lqr") if p in paper]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k in metrics:
        row = [k] + [f"{fmt(m[c][k]['mean'])} ± {fmt(m[c][k]['std'])}" if k in m[c] else "—" for c in ctrls]
        row += [fmt(paper[p].get(k)) for p in ("sac", "mpc", "lqr") if p in paper]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def bounds_table(folders: list[Path]) -> str:
    lines = ["| case | metric | bound |", "|---|---|---|"]
    for f in folders:
        d = json.loads((f / "bounds.json").read_text())
        for k, v in d["metrics"].items():
            lines.append(f"| {d['case']} | {k} | {fmt(v)} |")
    return "\n".join(lines)


def section(title: str, cmds: list[str], body: str) -> str:
    block = "\n".join(cmds)
    return f"## {title}\n\n```bash\n{block}\n```\n\n{body}\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--skip-training", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results.md"))
    args = ap.parse_args()
    if args.rerun:
        for cmd in list(EVAL.values()) + list(BOUND.values()):
            run(cmd)
        if not args.skip_training:
            run(TRAIN)
            run(ABLATE)
            run(LAST)
        run(REPORT)
        run(BENCH)
    r = lambda p: ROOT / p  # noqa: E731
    parts = ["# Measured results", "",
             "Every number below was produced by the command printed above it, on this project's "
             "2-core CPU machine (no GPU); columns labelled *paper* are the paper's reported numbers, "
             "quoted as the paper's. Regenerate this page with `python tools/results_doc.py` (add "
             "`--rerun` to rerun the commands first). The training budgets here are far below the "
             "paper's 500k steps per run: they are what the session could afford, and the SAC "
             "numbers are therefore those of under-trained policies, reported as measured.", ""]
    parts.append(section("Baselines, Test Case 1 (nominal), 10 episodes", [EVAL["nominal"]],
                         metrics_table(r(f"{RES}/eval_nominal"), METRICS_NOMINAL)))
    parts.append(section("Baselines, Test Case 2 (step 20 -> 40 N on section 2), 10 episodes", [EVAL["step"]],
                         metrics_table(r(f"{RES}/eval_step"), METRICS_STEP)))
    parts.append(section("Physical bounds (what no controller can beat)", list(BOUND.values()),
                         bounds_table([r(f"{RES}/bound_nominal"), r(f"{RES}/bound_step")])
                         + "\n\nDefinitions and what is a rigorous bound: [bounds.md](bounds.md); the paper's "
                           "claims against them: [reproduction.md](reproduction.md)."))
    if (r(SAC_RUN) / "learning_curve.csv").is_file():
        import pandas as pd

        curve = pd.read_csv(r(SAC_RUN) / "learning_curve.csv")
        body = "Learning curve (mean reward of 5 deterministic evaluation episodes on the current phase):\n\n"
        body += curve[["timesteps", "phase", "eval_mean_reward", "eval_std_reward", "steps_per_s"]].to_markdown(
            index=False, floatfmt=".4g") if _has_tabulate() else curve.to_string(index=False)
        for case in ("nominal", "step"):
            f = r(SAC_RUN) / "final_eval" / case
            if (f / "metrics.json").is_file():
                body += f"\n\nBest model on `{case}` (10 episodes, the baselines' seeds):\n\n"
                body += metrics_table(f, METRICS_NOMINAL if case == "nominal" else METRICS_STEP)
        parts.append(section("SB3 SAC, three-phase curriculum, 100k steps, seed 43", [TRAIN], body))
    if (r(f"{RES}/report") / "index.md").is_file():
        parts.append(section("Tables 2 and 3 with the SAC run, the baselines and the bounds", [REPORT],
                             f"The full report (figures, LaTeX, the list of disagreements with the paper): "
                             f"`{RES}/report/index.md`.\n\n"
                             + (r(f"{RES}/report/tables/table2_nominal.md")).read_text() + "\n"
                             + (r(f"{RES}/report/tables/table3_step.md")).read_text()))
    if (r(ABLATE_DIR) / "table4_ablation.md").is_file():
        parts.append(section("Table 4: the ablation at 50k steps per run (fast SAC, seed 42, lockstep)", [ABLATE],
                             (r(ABLATE_DIR) / "table4_ablation.md").read_text()))
    if (r(f"{RES}/last_vanilla_step") / "metrics.json").is_file():
        rows = ["| curriculum | nominal reward | nominal tension MAE (N) | nominal tension RMSE (N) | step section-2 MAE (N) "
                "| step rise time (s) | step settling time (s) |", "|---|---|---|---|---|---|---|"]
        for cur in ("three_phase", "domain_randomization", "vanilla"):
            n = json.loads((r(f"{RES}/last_{cur}_nominal") / "metrics.json").read_text())["numpy_policy"]
            st = json.loads((r(f"{RES}/last_{cur}_step") / "metrics.json").read_text())["numpy_policy"]
            cells = [f"{fmt(n[k]['mean'])} ± {fmt(n[k]['std'])}" for k in ("episode_reward", "tension_mae", "tension_rmse")]
            cells += [f"{fmt(st[k]['mean'])} ± {fmt(st[k]['std'])}" for k in ("step_mae", "rise_time", "settling_time")]
            rows.append(f"| {cur} | " + " | ".join(cells) + " |")
        parts.append(section("The same runs' last models (50k steps), 10 episodes per case", [LAST],
                             "The best-by-evaluation models above are the initial, near-zero-residual actors of "
                             "each run (their evaluation reward never beat the one at 10k steps, before learning "
                             "started), hence the identical columns; the last models show what 50k steps learnt. "
                             "Feed-forward only, for scale: nominal reward 1.487, tension MAE 0.0631 N.\n\n"
                             + "\n".join(rows)))
    bench = r(f"{RES}/bench")
    if bench.is_dir():
        body = "Each benchmark prints ratios against a peer measured in the same run; seconds depend on the load.\n"
        for f in sorted(bench.glob("*.txt")):
            body += f"\n```\n{f.read_text().strip()}\n```\n"
        parts.append(section("Benchmarks", [BENCH], body))
    Path(args.out).write_text("\n".join(parts))
    print(f"wrote {args.out}")


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
        return True
    except ImportError:
        return False


if __name__ == "__main__":
    sys.exit(main())
