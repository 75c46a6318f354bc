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

import numpy as np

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
ABLATE3_DIR = "runs/ablate_fast_50k_3s_bf16"
ABLATE3 = (f"r2r ablate algo=fast_sac 'algo.seeds=[42,43,44]' algo.total_timesteps=50000 algo.bf16=true "
           f"ablate_dir={ABLATE3_DIR}")
LAST3 = (f"for c in three_phase domain_randomization vanilla; do for s in 42 43 44; do for k in nominal step; do "
         f"r2r eval case=$k controller=numpy_policy "
         f"checkpoint={ABLATE3_DIR}/fast_sac_lockstep/${{c}}_s${{s}}/last_actor.npz figures=false "
         f"hydra.run.dir={RES}/last3_${{c}}_s${{s}}_${{k}}; done; done; done")
ABLATE100_DIR = "runs/ablate_fast_100k_bf16"
ABLATE100 = (f"OMP_NUM_THREADS=1 r2r ablate algo=fast_sac 'algo.seeds=[42]' algo.total_timesteps=100000 algo.bf16=true "
             f"ablate_dir={ABLATE100_DIR}")
LAST100 = (f"for c in three_phase domain_randomization vanilla; do for k in nominal step; do r2r eval case=$k "
           f"controller=numpy_policy checkpoint={ABLATE100_DIR}/fast_sac_lockstep/${{c}}_s42/last_actor.npz "
           f"figures=false hydra.run.dir={RES}/last100_${{c}}_${{k}}; done; done")
NOSTEP = ("'curriculum.phases=[{end:1.0,tension_range:[27.0,33.0],velocity_range:[0.0095,0.0105],"
          "step_probability:0.0}]'")
STEPS2 = ("'curriculum.phases=[{end:0.5,tension_range:[27.0,33.0],velocity_range:[0.0095,0.0105],"
          "step_probability:0.0},{end:1.0,tension_range:[20.0,40.0],velocity_range:[0.0095,0.0105],"
          "step_probability:0.5}]'")
LEARNED = "algo.actor.learn_std=true algo.actor.init_std=0.02"  # these runs' std (the default then)
PPO_RUNS = {  # run dir -> training command
    "runs/ppo_long400": (f"OMP_NUM_THREADS=1 r2r train algo=ppo curriculum=vanilla {NOSTEP} seed=0 {LEARNED} "
                         f"algo.max_iterations=400 algo.lr_final=3e-5 algo.eval_interval=10 algo.save_interval=50 "
                         f"hydra.run.dir=runs/ppo_long400"),
    "runs/ppo_long800": (f"OMP_NUM_THREADS=1 r2r train algo=ppo curriculum=vanilla {NOSTEP} seed=0 {LEARNED} "
                         f"algo.max_iterations=800 algo.lr_final=1e-5 algo.eval_interval=20 algo.save_interval=50 "
                         f"hydra.run.dir=runs/ppo_long800"),
    "runs/ppo_steps240": (f"OMP_NUM_THREADS=1 r2r train algo=ppo curriculum=vanilla {STEPS2} +case=step seed=0 "
                          f"{LEARNED} "
                          f"algo.max_iterations=240 algo.lr_final=3e-5 algo.eval_interval=10 algo.save_interval=50 "
                          f"hydra.run.dir=runs/ppo_steps240"),
}
FIXED_STD = "algo.actor.learn_std=false algo.actor.init_std"
for _name, _std, _extra in (("ppo_fix03", 0.03, "algo.max_iterations=400 algo.lr_final=3e-5 algo.eval_interval=10"),
                            ("ppo_fix05", 0.05, "algo.max_iterations=400 algo.lr_final=3e-5 algo.eval_interval=10"),
                            ("ppo_fix05_800", 0.05, "algo.max_iterations=800 algo.lr_final=1e-5 algo.eval_interval=20"),
                            ("ppo_fix05_1600", 0.05, "algo.max_iterations=1600 algo.lr_final=1e-5 algo.eval_interval=20"),
                            ("ppo_fix07_800", 0.07, "algo.max_iterations=800 algo.lr_final=1e-5 algo.eval_interval=20")):
    _save = 100 if _name.endswith("1600") else 50
    PPO_RUNS[f"runs/{_name}"] = (f"OMP_NUM_THREADS=1 r2r train algo=ppo curriculum=vanilla {NOSTEP} seed=0 {_extra} "
                                 f"algo.save_interval={_save} {FIXED_STD}={_std} hydra.run.dir=runs/{_name}")
PPO_RUNS["runs/ppo_fix05_s1"] = PPO_RUNS["runs/ppo_fix05"].replace("seed=0", "seed=1").replace(
    "runs/ppo_fix05", "runs/ppo_fix05_s1")
PPO_EVAL = ("for r in ppo_long400 ppo_long800 ppo_steps240 ppo_fix03 ppo_fix05 ppo_fix05_800 ppo_fix05_1600 ppo_fix07_800 ppo_fix05_s1; do for k in nominal step; do r2r eval case=$k "
            f"'controllers=[ppo,lqr,feedforward]' checkpoint=runs/$r figures=false hydra.run.dir={RES}/$r-$k; "
            "done; done")
# issue 16: the learner that works, the paper's recipe at the paper's budget, the leave-one-out ablation, the zoo
def seed_eval_loop(run_dir: str, prefix: str, which: str = "best") -> str:
    """Score each seed's ``which`` actor of a lockstep folder on both cases beside LQR and feed-forward."""
    return (f"for s in 42 43 44; do for k in nominal step; do r2r eval case=$k "
            f"'controllers=[numpy_policy,lqr,feedforward]' checkpoint={run_dir}/three_phase_s$s/{which}_actor.npz "
            f"figures=false hydra.run.dir={RES}/{prefix}_s${{s}}_$k; done; done")


def residual_job(run_dir: str, options: str, steps: int, prefix: str) -> tuple[str, str, str]:
    """(training command, best-actor scoring loop, last-actor scoring loop) of a 3-seed residual_sac job."""
    train = (f"OMP_NUM_THREADS=1 r2r train algo=residual_sac {options + ' ' if options else ''}'algo.seeds=[42,43,44]' "
             f"algo.total_timesteps={steps} curriculum=three_phase hydra.run.dir={run_dir}")
    return train, seed_eval_loop(run_dir, prefix), seed_eval_loop(run_dir, f"{prefix}_last", "last")


RESID_RUN = "runs/residual_v2_200k"
RESID, RESID_EVAL, RESID_LAST_EVAL = residual_job(RESID_RUN, "", 200000, "residual2")
EVF_RUN = "runs/residual_v2_evalfinal_200k"
EVF, EVF_EVAL, EVF_LAST_EVAL = residual_job(EVF_RUN, "algo.eval_on=final", 200000, "residual2_evf")
EVF500_RUN = "runs/residual_evf_500k"
EVF500, EVF500_EVAL, EVF500_LAST_EVAL = residual_job(EVF500_RUN, "algo.eval_on=final", 500000, "residual_evf500")
EVF10_RUN = "runs/residual_evf10_300k"
EVF10, EVF10_EVAL, EVF10_LAST_EVAL = residual_job(EVF10_RUN, "algo.eval_on=final eval.n_episodes=10", 300000,
                                                  "residual_evf10")
V1_RUN = "runs/residual_3s_300k"
V1, V1_EVAL, V1_LAST_EVAL = residual_job(V1_RUN, "algo.init_ent_coef=0.01 algo.init_log_std=-2.0", 300000, "residual")
PAPER500_RUN = "runs/paper_recipe_500k"
PAPER500 = (f"OMP_NUM_THREADS=1 r2r train algo=fast_sac algo.bf16=true seed=43 curriculum=three_phase "
            f"hydra.run.dir={PAPER500_RUN}")
PAPER500_EVAL = (f"for m in best last; do for k in nominal step; do r2r eval case=$k "
                 f"'controllers=[numpy_policy,lqr,feedforward]' checkpoint={PAPER500_RUN}/three_phase_s43/${{m}}_actor.npz "
                 f"figures=false hydra.run.dir={RES}/paper500_${{m}}_$k; done; done")
PAPER500DV_RUN = "runs/paper_recipe_500k_dr_vanilla"
PAPER500DV = (f"OMP_NUM_THREADS=1 r2r train algo=fast_sac algo.bf16=true 'algo.seeds=[43]' "
              f"'algo.curricula=[domain_randomization,vanilla]' hydra.run.dir={PAPER500DV_RUN}")
PAPER500DV_EVAL = (f"for c in domain_randomization vanilla; do for m in best last; do for k in nominal step; do "
                   f"r2r eval case=$k 'controllers=[numpy_policy,lqr,feedforward]' "
                   f"checkpoint={PAPER500DV_RUN}/${{c}}_s43/${{m}}_actor.npz figures=false "
                   f"hydra.run.dir={RES}/paper500_${{c}}_${{m}}_$k; done; done; done")
LOO_DIR = "runs/ablate_residual_v1_50k"
LOO = (f"OMP_NUM_THREADS=1 r2r ablate ablation=residual_v1 algo.total_timesteps=50000 ablate_dir={LOO_DIR}")
ZOO_EVAL = (f"for k in nominal step; do r2r eval case=$k 'controllers=[sac,lqr,mpc,pi,feedforward]' "
            f"checkpoint=zoo:three_phase_s43 figures=false hydra.run.dir={RES}/zoo_$k; done")
MPC_BENCH = f"mkdir -p {RES} && OMP_NUM_THREADS=1 python benchmarks/mpc_solve.py > {RES}/mpc_solve.txt"
PREVIEW_EVAL = (f'r2r eval case=step "controllers=[mpc,mpc_preview,mpc_cvxpy,lqr]" figures=false '
                f'hydra.run.dir={RES}/eval_preview')
SIX_CASE = ('plant=six_section case=step "case.reference.tension=[28,36,20,40,24,32]" '
            '"case.reference.steps=[{time:0.5,section:3,value:44.0}]" case.stepped_section=3')
DESIGN_EVAL = (f"for dp in reference nominal; do for c in lqr mpc; do "
               f"r2r eval case=step controller=$c controller.design_point=$dp figures=false "
               f"hydra.run.dir={RES}/dp_step_${{c}}_$dp; "
               f"r2r eval {SIX_CASE} controller=$c controller.design_point=$dp figures=false "
               f"hydra.run.dir={RES}/dp_six_${{c}}_$dp; done; done")
MISMATCH_CASES = ("mismatch_ea_low", "mismatch_ea_high", "mismatch_fb_low", "mismatch_fb_high", "mismatch_j_low",
                  "mismatch_j_high", "mismatch_per_roller", "load_disturbance")
MISMATCH_EVAL = (f"for k in step {' '.join(MISMATCH_CASES)}; do r2r eval case=$k "
                 f"'controllers=[lqr,mpc,pi,sac,feedforward]' checkpoint=zoo:three_phase_s43 figures=false "
                 f"hydra.run.dir={RES}/mismatch_$k; done")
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


KEPT_NOTE = ("*Kept from an earlier render: the run folders of this section are not on the machine that "
             "rendered this page; the commands above regenerate them.*")


def previous_sections(path: Path) -> dict[str, str]:
    """The ``## `` sections of an earlier render of the page, by title (text up to the next one)."""
    if not path.is_file():
        return {}
    out, title, lines = {}, None, []
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            if title is not None:
                out[title] = "\n".join(lines).rstrip() + "\n"
            title, lines = line[3:].strip(), [line]
        elif title is not None:
            lines.append(line)
    if title is not None:
        out[title] = "\n".join(lines).rstrip() + "\n"
    return out


def kept(previous: dict[str, str], title: str) -> list[str]:
    """The earlier render of section ``title`` (marked as kept), or nothing."""
    if title not in previous:
        return []
    text = previous[title]
    return [text if KEPT_NOTE in text else text.rstrip() + "\n\n" + KEPT_NOTE + "\n"]


def seed_stats_table(rows: dict[str, dict[str, list[float]]], cols: list[tuple[str, str]]) -> str:
    """Markdown table of mean ± std over seeds: ``rows[label][metric] = [value per seed]``."""
    head = "| curriculum | " + " | ".join(c[1] for c in cols) + " |"
    lines = [head, "|---|" + "---|" * len(cols)]
    for label, m in rows.items():
        cells = []
        for key, _ in cols:
            v = np.asarray(m.get(key, []), float)
            v = v[np.isfinite(v)]
            cells.append(f"{fmt(v.mean())} ± {fmt(v.std())} (n={v.size})" if v.size else "—")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def frame_markdown(df) -> str:
    """A pandas frame as a markdown table (numbers to 5 significant digits; no tabulate needed)."""
    cell = lambda v: f"{v:.5g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def ppo_section(r) -> str:
    """PPO runs: eval-curve milestones and both cases against the LQR and feed-forward."""
    import pandas as pd

    body = ("rsl-rl PPO on the batched torch line (512 lines unless the command says `num_envs`, 128 steps per "
            "line per iteration, CPU, 1 torch thread; wall time is training time with the scoring excluded). `eval_curve.csv` milestones "
            "(nominal or step case, the case's own 10 test episodes):\n\n")
    for run_dir in PPO_RUNS:
        f = r(run_dir) / "eval_curve.csv"
        if not (r(run_dir) / "summary.json").is_file():  # not finished
            continue
        c = pd.read_csv(f)
        summ = json.loads((r(run_dir) / "summary.json").read_text())
        case = summ.get("eval", {}).get("case", "nominal")
        ff = summ.get("eval", {}).get("feedforward_mean_episode_reward")
        body += f"`{run_dir}` (scored on `{case}`; feed-forward only: {fmt(ff)}):\n\n"
        pick = sorted({0, len(c) // 4, len(c) // 2, 3 * len(c) // 4, len(c) - 1})
        body += frame_markdown(c.iloc[pick]) + "\n\n"
    for run_dir in PPO_RUNS:
        name = Path(run_dir).name
        for case in ("nominal", "step"):
            f = r(f"{RES}/{name}-{case}")
            if (f / "metrics.json").is_file():
                body += f"`{run_dir}` policy on `{case}` (10 episodes):\n\n"
                body += metrics_table(f, METRICS_NOMINAL if case == "nominal" else METRICS_STEP) + "\n\n"
    return body


def last_models_table(r, prefix: str) -> str:
    """Nominal and step metrics of the last models of the three seed-42 ablation runs."""
    rows = ["| curriculum | nominal reward | nominal tension MAE (N) | nominal tension RMSE (N) | step section-2 MAE (N) "
            "| step rise time (s) | step settling time (s) |", "|---|---|---|---|---|---|---|"]
    for cur in ("three_phase", "domain_randomization", "vanilla"):
        n = json.loads((r(f"{RES}/{prefix}_{cur}_nominal") / "metrics.json").read_text())["numpy_policy"]
        st = json.loads((r(f"{RES}/{prefix}_{cur}_step") / "metrics.json").read_text())["numpy_policy"]
        cells = [f"{fmt(n[k]['mean'])} ± {fmt(n[k]['std'])}" for k in ("episode_reward", "tension_mae", "tension_rmse")]
        cells += [f"{fmt(st[k]['mean'])} ± {fmt(st[k]['std'])}" for k in ("step_mae", "rise_time", "settling_time")]
        rows.append(f"| {cur} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def seed_rows(r, prefix: str, seeds, label: str) -> str:
    """One row per seed (numpy actor vs LQR in the same evaluation), then the mean ± std row."""
    head = ("| run | nominal tension MAE (N) | LQR, same run | nominal reward | step section-2 MAE (N) | LQR, same run "
            "| step rise time (s) | step settling time (s) |")
    rows = [head, "|" + "---|" * 8]
    agg: dict[str, list[float]] = {}
    for s in seeds:
        fn, fs = r(f"{RES}/{prefix}_s{s}_nominal") / "metrics.json", r(f"{RES}/{prefix}_s{s}_step") / "metrics.json"
        if not (fn.is_file() and fs.is_file()):
            continue
        n, st = json.loads(fn.read_text()), json.loads(fs.read_text())
        vals = [n["numpy_policy"]["tension_mae"]["mean"], n["lqr"]["tension_mae"]["mean"],
                n["numpy_policy"]["episode_reward"]["mean"], st["numpy_policy"]["step_mae"]["mean"],
                st["lqr"]["step_mae"]["mean"], st["numpy_policy"]["rise_time"]["mean"],
                st["numpy_policy"]["settling_time"]["mean"]]
        for k, v in enumerate(vals):
            agg.setdefault(str(k), []).append(v)
        rows.append(f"| {label} seed {s} | " + " | ".join(fmt(v) for v in vals) + " |")
    if agg:
        cells = []
        for k in range(7):
            a = np.asarray([v for v in agg[str(k)] if v is not None and v == v], dtype=float)
            cells.append(f"{fmt(a.mean())} ± {fmt(a.std())}" if a.size else "—")
        rows.append("| mean ± std over seeds | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def cpu_label() -> str:
    """The CPU features a wall time was measured with (the machine rendering is the one that ran them)."""
    from r2r_toolkit.cpu import cpu_description

    d = cpu_description()
    return f"{d['model']}, {d['cores']} cores, features: {', '.join(d['features']) or 'no AVX2'}"


DIAG_COLS = ["timesteps", "ent_coef", "entropy", "policy_std", "critic_loss", "q_mean", "mc_return", "q_bias",
             "ep_tension", "ep_success", "ep_reward", "hard_limit_fraction"]


def diag_excerpt(path: Path, what: str = "") -> str:
    """Rows of a run's diagnostics.csv at a few points of training (docs/sac_diagnosis.md reads them)."""
    import pandas as pd

    if not path.is_file():
        return ""
    d = pd.read_csv(path)
    pick = sorted({0, 1, 2, 3, len(d) // 4, len(d) // 2, 3 * len(d) // 4, len(d) - 1} & set(range(len(d))))
    return (f"\n\nInstruments of the run{' (' + what + ')' if what else ''} (`diagnostics.csv`; columns in "
            "docs/sac_diagnosis.md; Q, the return and the ep_ sums in the task's reward units):\n\n"
            + frame_markdown(d.iloc[pick][[c for c in DIAG_COLS if c in d]]))


def issue16_sections(r, previous: dict[str, str]) -> list[str]:
    """The learner that works, the paper's recipe at 500k steps, the leave-one-out ablation, the zoo."""
    import pandas as pd

    parts: list[str] = []
    for title, run_dir, cmds, prefix in (
            ("residual_sac: three-phase curriculum, seeds 42-44, 200k steps (lockstep)", RESID_RUN,
             [RESID, RESID_EVAL, RESID_LAST_EVAL], "residual2"),
            ("residual_sac with algo.eval_on=final (best model chosen on the last phase's distribution), "
             "200k steps", EVF_RUN, [EVF, EVF_EVAL, EVF_LAST_EVAL], "residual2_evf"),
            ("residual_sac v1 (narrow start: alpha_0 0.01, std 0.135): three-phase, seeds 42-44, 300k steps", V1_RUN,
             [V1, V1_EVAL, V1_LAST_EVAL], "residual"),
            ("residual_sac with algo.eval_on=final at the paper's budget, 500k steps, seeds 42-44", EVF500_RUN,
             [EVF500, EVF500_EVAL, EVF500_LAST_EVAL], "residual_evf500"),
            ("residual_sac with algo.eval_on=final and 10 selection episodes (eval.n_episodes=10), 300k steps, "
             "seeds 42-44", EVF10_RUN, [EVF10, EVF10_EVAL, EVF10_LAST_EVAL], "residual_evf10")):
        if not (r(run_dir) / "summary.json").is_file():
            parts += kept(previous, title)
            continue
        summ = json.loads((r(run_dir) / "summary.json").read_text())
        body = ("Best model of each run (by the evaluation reward during training, as the paper selects), "
                "scored on both test cases, 10 episodes, beside the tuned LQR in the same evaluation:\n\n")
        body += seed_rows(r, prefix, (42, 43, 44), "residual_sac")
        walls = {x["run"]: x["wall_time_s"] for x in summ["runs"]}
        bf16 = {x.get("bf16") for x in summ["runs"]}
        body += (f"\n\nWall time of the whole lockstep job (3 runs, one process, one torch thread, sharing the "
                 f"2 cores with other jobs; {cpu_label()}): {fmt(max(walls.values()) / 60)} min; bf16 {sorted(bf16)}; best models at "
                 "steps " + ", ".join(f"{x['run']} {x['best_timesteps']}" for x in summ["runs"]) + ".")
        body += "\n\nThe last model of each run, the same evaluations:\n\n"
        body += seed_rows(r, f"{prefix}_last", (42, 43, 44), "residual_sac last")
        body += diag_excerpt(r(run_dir) / "three_phase_s43" / "diagnostics.csv", "seed 43")
        parts.append(section(title, cmds, body))
    title = "The paper's SAC recipe at the paper's budget: 500k steps, three-phase, seed 43 (fast SAC bf16)"
    if (r(PAPER500_RUN) / "summary.json").is_file():
        body = "Best and last model on both cases, 10 episodes, beside the LQR in the same evaluation:\n\n"
        rows = ["| model | nominal tension MAE (N) | LQR | nominal reward | step section-2 MAE (N) | LQR |",
                "|---|---|---|---|---|---|"]
        for m in ("best", "last"):
            fn, fs = r(f"{RES}/paper500_{m}_nominal") / "metrics.json", r(f"{RES}/paper500_{m}_step") / "metrics.json"
            if fn.is_file() and fs.is_file():
                n, st = json.loads(fn.read_text()), json.loads(fs.read_text())
                rows.append(f"| {m} | {fmt(n['numpy_policy']['tension_mae']['mean'])} | "
                            f"{fmt(n['lqr']['tension_mae']['mean'])} | {fmt(n['numpy_policy']['episode_reward']['mean'])} "
                            f"| {fmt(st['numpy_policy']['step_mae']['mean'])} | {fmt(st['lqr']['step_mae']['mean'])} |")
        summ = json.loads((r(PAPER500_RUN) / "summary.json").read_text())["runs"][0]
        body += "\n".join(rows) + (f"\n\nWall time {fmt(summ['wall_time_s'] / 60)} min ({cpu_label()}, "
                                   f"sharing the 2 cores), best model at step "
                                   f"{summ['best_timesteps']}.")
        body += diag_excerpt(r(PAPER500_RUN) / "three_phase_s43" / "diagnostics.csv")
        parts.append(section(title, [PAPER500, PAPER500_EVAL], body))
    else:
        parts += kept(previous, title)
    title = "Table 4 at the paper's budget: the paper's recipe, 500k steps, seed 43, each curriculum (fast SAC bf16)"
    if (r(PAPER500DV_RUN) / "summary.json").is_file():
        rows = ["| curriculum | model (step) | nominal tension MAE (N) | nominal RMSE (N) | nominal reward | "
                "step section-2 MAE (N) | rise (s) | settling (s) | paper: nominal MAE / step MAE / rise / settling |",
                "|---|---|---|---|---|---|---|---|---|"]
        paper = {"three_phase": "0.0036 / 0.336 / 0.12 / 0.31", "domain_randomization": "0.0088 / 0.533 / 0.18 / 0.31",
                 "vanilla": "0.0036 / 0.872 / - / 0.31"}
        summ = {x["run"]: x for x in json.loads((r(PAPER500_RUN) / "summary.json").read_text())["runs"]}
        summ.update({x["run"]: x for x in json.loads((r(PAPER500DV_RUN) / "summary.json").read_text())["runs"]})
        for cur in ("three_phase", "domain_randomization", "vanilla"):
            for m in ("best", "last"):
                pre = f"{RES}/paper500_{m}" if cur == "three_phase" else f"{RES}/paper500_{cur}_{m}"
                fn, fs = r(f"{pre}_nominal") / "metrics.json", r(f"{pre}_step") / "metrics.json"
                if not (fn.is_file() and fs.is_file()):
                    continue
                n = json.loads(fn.read_text())["numpy_policy"]
                st = json.loads(fs.read_text())["numpy_policy"]
                at = summ.get(f"{cur}_s43", {}).get("best_timesteps") if m == "best" else 500000
                rows.append(f"| {cur} | {m} ({at}) | {fmt(n['tension_mae']['mean'])} | {fmt(n['tension_rmse']['mean'])} "
                            f"| {fmt(n['episode_reward']['mean'])} | {fmt(st['step_mae']['mean'])} "
                            f"| {fmt(st['rise_time']['mean'])} | {fmt(st['settling_time']['mean'])} | {paper[cur]} |")
        walls = {k: v["wall_time_s"] for k, v in summ.items()}
        ref = {}
        for k in ("nominal", "step"):
            f = r(f"{RES}/paper500_domain_randomization_last_{k}") / "metrics.json"
            if f.is_file():
                d = json.loads(f.read_text())
                key = "tension_mae" if k == "nominal" else "step_mae"
                ref[k] = (d["feedforward"][key]["mean"], d["lqr"][key]["mean"])
        same = ""
        if len(ref) == 2:
            same = (f" In the same evaluations the feed-forward alone scores {fmt(ref['nominal'][0])} N nominal and "
                    f"{fmt(ref['step'][0])} N step section-2 MAE, the tuned LQR {fmt(ref['nominal'][1])} N and "
                    f"{fmt(ref['step'][1])} N.")
        body = ("10 episodes per case; the paper's numbers in the last column are the paper's." + same
                + " three_phase is the run of the section above; domain_randomization and vanilla ran in one "
                "lockstep job.\n\n" + "\n".join(rows)
                + f"\n\nWall time ({cpu_label()}, one torch thread, sharing the 2 cores): "
                + ", ".join(f"{k} {fmt(v / 60)} min" for k, v in walls.items()) + ".")
        for cur in ("domain_randomization", "vanilla"):
            body += diag_excerpt(r(PAPER500DV_RUN) / f"{cur}_s43" / "diagnostics.csv", cur)
        parts.append(section(title, [PAPER500, PAPER500_EVAL, PAPER500DV, PAPER500DV_EVAL], body))
    else:
        parts += kept(previous, title)
    title = "Leave one out (residual_sac v1, narrow start), 50k steps, seeds 42-44"
    if (r(LOO_DIR) / "ablation_residual_v1.md").is_file():
        parts.append(section(title, [LOO], (r(LOO_DIR) / "ablation_residual_v1.md").read_text()))
    else:
        parts += kept(previous, title)
    title = "The zoo policy zoo:three_phase_s43 beside the baselines, 10 episodes"
    if (r(f"{RES}/zoo_step") / "metrics.json").is_file():
        body = ""
        for k in ("nominal", "step"):
            body += f"Case `{k}`:\n\n" + metrics_table(r(f"{RES}/zoo_{k}"), METRICS_NOMINAL if k == "nominal"
                                                        else METRICS_STEP) + "\n\n"
        parts.append(section(title, [ZOO_EVAL], body))
    else:
        parts += kept(previous, title)
    del pd
    return parts


def issue17_sections(r, previous: dict[str, str]) -> list[str]:
    """The MPC's speed, its preview against the bounds, the design point, mismatch cases."""
    parts = []
    title = "MPC solve time: the condensed solver beside its cvxpy reference"
    if r(f"{RES}/mpc_solve.txt").is_file():
        body = ("One seeded episode per plant and case, each controller driving its own env; `mpc` is the "
                "default (`controller=mpc`), `mpc_cvxpy` the same QP in cvxpy. The action difference is that "
                "of two closed loops (round-off amplified by the loop gain); on identical observations the two "
                "agree to 1e-6 or better at every step (`tests/test_controllers.py`).\n\n```\n"
                + r(f"{RES}/mpc_solve.txt").read_text().strip() + "\n```\n")
        parts.append(section(title, [MPC_BENCH], body))
    else:
        parts += kept(previous, title)
    title = "MPC with preview of the recipe, against the causal and clairvoyant bounds (step case)"
    fb = r(f"{RES}/bound_step") / "bounds.json"
    if (r(f"{RES}/eval_preview") / "metrics.json").is_file():
        body = metrics_table(r(f"{RES}/eval_preview"), METRICS_STEP)
        if fb.is_file():
            tr = json.loads(fb.read_text())["details"]["tracking"]
            rows = [f"| {kind} | {fmt(tr[kind]['step_mae'])} | {fmt(tr[kind]['step_rmse'])} |"
                    for kind in ("causal", "clairvoyant") if kind in tr]
            body += ("\n\nThe tracking bounds of the same case (`r2r bound case=step`): no causal controller "
                     "can beat the causal ones; `mpc_preview` knows the schedule, so only the clairvoyant ones "
                     "bind it.\n\n| bound | step section-2 MAE (N) | step section-2 RMSE (N) |\n|---|---|---|\n"
                     + "\n".join(rows))
        parts.append(section(title, [PREVIEW_EVAL, BOUND["step"]], body))
    else:
        parts += kept(previous, title)
    title = "Design point: linearised at the reference in force vs at 30 N"
    if (r(f"{RES}/dp_six_mpc_nominal") / "metrics.json").is_file():
        lines = ["| case | controller | design point | tension MAE (N) | stepped-section MAE (N) | rise time (s) "
                 "| settling time (s) | adjacent max deviation (N) |", "|---|---|---|---|---|---|---|---|"]
        for case, label in (("step", "paper step"), ("six", "six sections [28,36,20,40,24,32], s3 -> 44 N")):
            for c in ("lqr", "mpc"):
                for dp in ("reference", "nominal"):
                    m = json.loads((r(f"{RES}/dp_{case}_{c}_{dp}") / "metrics.json").read_text())[c]
                    lines.append(f"| {label} | {c} | {dp} | " + " | ".join(
                        fmt(m[k]["mean"]) for k in ("tension_mae", "step_mae", "rise_time", "settling_time",
                                                    "adjacent_max_deviation")) + " |")
        body = ("10 episodes each. EA = 2400 N is large against these tensions, so the Jacobian moves "
                "little with the operating point and so do the scores; the default is the reference "
                "because it is the right linearisation, not because it wins here.\n\n" + "\n".join(lines))
        parts.append(section(title, [DESIGN_EVAL], body))
    else:
        parts += kept(previous, title)
    title = "Model mismatch and load disturbance"
    if (r(f"{RES}/mismatch_load_disturbance") / "metrics.json").is_file():
        ctrls = ("lqr", "mpc", "pi", "sac", "feedforward")
        lines = ["| case | " + " | ".join(f"{c} tension MAE / section-2 MAE / s2 steady-state (N)" for c in ctrls)
                 + " |", "|---|" + "---|" * len(ctrls)]
        for k in ("step",) + MISMATCH_CASES:
            f = r(f"{RES}/mismatch_{k}") / "metrics.json"
            if not f.is_file():
                continue
            m = json.loads(f.read_text())
            cells = []
            for c in ctrls:
                d = m[c]
                cells.append(f"{fmt(d['tension_mae']['mean'])} / {fmt(d['tension_mae_s2']['mean'])} / "
                             f"{fmt(d['steady_state_error_s2']['mean'])}")
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        body = ("10 episodes per case, the same seeds for every controller; `sac` is `zoo:three_phase_s43` "
                "(trained on the design line only), the model-based controllers are designed on the design "
                "line, and the feed-forward is the design line's. `step` is the paper's Test Case 2 on the "
                "design line, for reference.\n\n" + "\n".join(lines))
        parts.append(section(title, [MISMATCH_EVAL], body))
    else:
        parts += kept(previous, title)
    return parts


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
            for cmd in (ABLATE, LAST, ABLATE3, LAST3, ABLATE100, LAST100, RESID, EVF, V1, PAPER500, LOO):
                run(cmd)
        for cmd in (RESID_EVAL, RESID_LAST_EVAL, EVF_EVAL, EVF_LAST_EVAL, V1_EVAL, V1_LAST_EVAL, PAPER500_EVAL,
                    PAPER500DV_EVAL, EVF500_EVAL, EVF500_LAST_EVAL, EVF10_EVAL, EVF10_LAST_EVAL, ZOO_EVAL,
                    MPC_BENCH, PREVIEW_EVAL, DESIGN_EVAL, MISMATCH_EVAL):
            run(cmd)
        run(REPORT)
        run(BENCH)
    r = lambda p: ROOT / p  # noqa: E731
    previous = previous_sections(Path(args.out))
    parts = ["# Measured results", "",
             "Every number below was produced by the command printed above it, on this project's "
             "2-core CPU machine (no GPU); columns labelled *paper* are the paper's reported numbers, "
             "quoted as the paper's. Regenerate this page with `python tools/results_doc.py` (add "
             "`--rerun` to rerun the commands first). The training budgets here are far below the "
             "paper's 500k steps per run: they are what the session could afford, and the SAC "
             "numbers are therefore those of under-trained policies, reported as measured.", ""]
    for case, title, metrics in (("nominal", "Baselines, Test Case 1 (nominal), 10 episodes", METRICS_NOMINAL),
                                 ("step", "Baselines, Test Case 2 (step 20 -> 40 N on section 2), 10 episodes",
                                  METRICS_STEP)):
        if (r(f"{RES}/eval_{case}") / "metrics.json").is_file():
            parts.append(section(title, [EVAL[case]], metrics_table(r(f"{RES}/eval_{case}"), metrics)))
        else:
            parts += kept(previous, title)
    title = "Physical bounds (what no controller can beat)"
    if all((r(f"{RES}/bound_{c}") / "bounds.json").is_file() for c in ("nominal", "step")):
        parts.append(section(title, list(BOUND.values()),
                             bounds_table([r(f"{RES}/bound_nominal"), r(f"{RES}/bound_step")])
                             + "\n\nDefinitions and what is a rigorous bound: [bounds.md](bounds.md); the paper's "
                               "claims against them: [reproduction.md](reproduction.md)."))
    else:
        parts += kept(previous, title)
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
    else:
        parts += kept(previous, "SB3 SAC, three-phase curriculum, 100k steps, seed 43")
    if (r(f"{RES}/report") / "index.md").is_file():
        parts.append(section("Tables 2 and 3 with the SAC run, the baselines and the bounds", [REPORT],
                             f"The full report (figures, LaTeX, the list of disagreements with the paper): "
                             f"`{RES}/report/index.md`.\n\n"
                             + (r(f"{RES}/report/tables/table2_nominal.md")).read_text() + "\n"
                             + (r(f"{RES}/report/tables/table3_step.md")).read_text()))
    else:
        parts += kept(previous, "Tables 2 and 3 with the SAC run, the baselines and the bounds")
    if (r(ABLATE_DIR) / "table4_ablation.md").is_file():
        parts.append(section("Table 4: the ablation at 50k steps per run (fast SAC, seed 42, lockstep)", [ABLATE],
                             (r(ABLATE_DIR) / "table4_ablation.md").read_text()))
    else:
        parts += kept(previous, "Table 4: the ablation at 50k steps per run (fast SAC, seed 42, lockstep)")
    if (r(f"{RES}/last_vanilla_step") / "metrics.json").is_file():
        parts.append(section("The same runs' last models (50k steps), 10 episodes per case", [LAST],
                             "The best-by-evaluation models above are the initial, near-zero-residual actors of "
                             "each run (their evaluation reward never beat the one at 10k steps, before learning "
                             "started), hence the identical columns; the last models show what 50k steps learnt. "
                             "Feed-forward only, for scale: nominal reward 1.487, tension MAE 0.0631 N.\n\n"
                             + last_models_table(r, "last")))
    else:
        parts += kept(previous, "The same runs' last models (50k steps), 10 episodes per case")
    t100 = "Table 4: the ablation at 100k steps per run (fast SAC bf16, seed 42, lockstep)"
    if (r(ABLATE100_DIR) / "table4_ablation.md").is_file():
        body = (r(ABLATE100_DIR) / "table4_ablation.md").read_text()
        if (r(f"{RES}/last100_vanilla_step") / "metrics.json").is_file():
            body += ("\n\nThe last (100k-step) models of the same runs, 10 episodes per case (feed-forward only, "
                     "for scale: nominal reward 1.487, tension MAE 0.0631 N):\n\n" + last_models_table(r, "last100"))
        parts.append(section(t100, [ABLATE100, LAST100], body))
    else:
        parts += kept(previous, t100)
    t4 = "Table 4: the ablation at 50k steps per run (fast SAC bf16, seeds 42-44, lockstep)"
    if (r(ABLATE3_DIR) / "table4_ablation.md").is_file():
        body = (r(ABLATE3_DIR) / "table4_ablation.md").read_text()
        rows3: dict[str, dict[str, list[float]]] = {}
        for cur in ("three_phase", "domain_randomization", "vanilla"):
            m: dict[str, list[float]] = {}
            for seed in (42, 43, 44):
                for case, keys in (("nominal", ("episode_reward", "tension_mae")),
                                   ("step", ("step_mae", "rise_time", "settling_time"))):
                    f = r(f"{RES}/last3_{cur}_s{seed}_{case}") / "metrics.json"
                    if f.is_file():
                        d = json.loads(f.read_text())["numpy_policy"]
                        for k in keys:
                            m.setdefault(f"{case}_{k}", []).append(d[k]["mean"])
            rows3[cur] = m
        if any(rows3.values()):
            body += ("\n\nThe last (50k-step) models of the same nine runs, 10 episodes per case, mean ± std over "
                     "seeds of each seed's mean (n: seeds with a finite value; a rise or settling time is "
                     "undefined when the tension never enters the band):\n\n")
            body += seed_stats_table(rows3, [("nominal_episode_reward", "nominal reward"),
                                             ("nominal_tension_mae", "nominal tension MAE (N)"),
                                             ("step_step_mae", "step section-2 MAE (N)"),
                                             ("step_rise_time", "step rise time (s)"),
                                             ("step_settling_time", "step settling time (s)")])
        parts.append(section(t4, [ABLATE3, LAST3], body))
    else:
        parts += kept(previous, t4)
    parts += issue16_sections(r, previous)
    parts += issue17_sections(r, previous)
    tp = "PPO on the batched torch line (rsl-rl), CPU"
    if any((r(d) / "summary.json").is_file() for d in PPO_RUNS):
        parts.append(section(tp, [*PPO_RUNS.values(), PPO_EVAL], ppo_section(r)))
    else:
        parts += kept(previous, tp)
    bench = r(f"{RES}/bench")
    if bench.is_dir():
        body = "Each benchmark prints ratios against a peer measured in the same run; seconds depend on the load.\n"
        for f in sorted(bench.glob("*.txt")):
            body += f"\n```\n{f.read_text().strip()}\n```\n"
        parts.append(section("Benchmarks", [BENCH], body))
    else:
        parts += kept(previous, "Benchmarks")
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
