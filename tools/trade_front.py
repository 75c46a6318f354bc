"""The nominal reward against the mismatch cases' line MAE: the linear family's front, and where learners sit.

    python tools/trade_front.py [--cases mismatch_ea_high,...] [--q-tension 5000,10000,...] [--q-velocity ...]
                                [--r ...] [--ema both|false|true] [--reward-velocity 1,16,64,...]
                                [--jobs 2] [--runs <run dir> ...] [--csv out.csv] [--figure out.png]

Item 3 of "learning you can trust" asks the learned controller for a nominal episode reward above
the tuned LQR's; item 4 for a line MAE on each mismatch case at or below it. This tool scores
linear designs on the nominal case and on each of ``--cases``, each on the case's own episodes (the
harness's seeds, so the tuned LQR's row is its own numbers in every final evaluation):

* a grid of LQR weights, ``q_tension`` x ``q_velocity`` x ``r``, on the plain and (``--ema``) the
  EMA-augmented design model, every other setting that of ``controller=lqr``;
* the reward-weighted LQR (``controller=lqr_reward``: the reward's own quadratic terms) with the
  reward's velocity weight ``w_v`` multiplied by each of ``--reward-velocity`` in its design (the
  scores are the paper's reward; ``algo.velocity_weight_scale`` gives the learner the same cost);
* the MPC, for reference.

For each case it prints the family's Pareto front (highest nominal reward, lowest line MAE) and the
designs in the corner both items ask for: a nominal reward at or above the tuned LQR's and a line
MAE at or below it, one of them strictly; then the designs in that corner on every case at once.
``--runs`` adds learners of ``r2r train ... final_eval.cases=[nominal,<cases>...]`` (their last and
selected models, from ``final_scores.json``, scored on the same episodes). ``--csv`` writes one row
per design and case (pandas reads it), ``--figure`` one panel per case (matplotlib). It is a
finding about the designs scored, not a bound over all controllers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

COLUMNS = ("case", "controller", "family", "augment_ema", "q_tension", "q_velocity", "r", "reward_velocity",
           "nominal_reward", "nominal_mae", "line_mae", "s2_mae", "front", "corner")
LINEAR = ("tuned", "lqr", "lqr_ema", "lqr_reward_v")


def _floats(text: str, flag: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"{flag}={text!r}: must be comma-separated positive numbers") from None
    if not values or any(not v > 0 for v in values):
        raise SystemExit(f"{flag}={text!r}: must be comma-separated positive numbers")
    return values


def _controller(p: dict, cfg, plant, task):
    """The design of point ``p``, built from its conf/controller entry as the harness builds it."""
    from omegaconf import OmegaConf

    from r2r_toolkit.controllers.factory import build_controller, load_controller_node

    name = p.get("named") or ("lqr_reward" if "reward_velocity" in p else "lqr")
    node = load_controller_node(cfg, name)
    design = task
    if "reward_velocity" in p:  # the reward's LQ weights with w_v scaled, in the design only
        design = dataclasses.replace(task, reward=dataclasses.replace(task.reward, w_v=task.reward.w_v * p["reward_velocity"]))
    elif name == "lqr":  # controller=lqr with the point's weights and design model
        node = OmegaConf.merge(node, {k: p[k] for k in ("q_tension", "q_velocity", "r", "augment_ema")})
    return build_controller(node, plant, design, name)


def score_points(cases: list[str], points: list[dict]) -> list[dict]:
    """Each design scored on nominal and on every case of ``cases``.

    Returns one dict per point: its description, ``nominal_reward`` and ``nominal_mae`` [N], and
    ``line:<case>`` and ``s2:<case>`` [N] (the line MAE, the second section's MAE), by the harness's
    own metrics on each case's own episodes.
    """
    from plan_track import scores

    from r2r_toolkit.config import compose, plant_from_cfg, task_from_cfg

    out = [dict(p) for p in points]
    for c in ("nominal", *cases):
        cfg = compose("eval", [f"case={c}"])
        plant, task = plant_from_cfg(cfg.plant), task_from_cfg(cfg.task)
        ctrls = {i: _controller(p, cfg, plant, task) for i, p in enumerate(points)}
        for i, (e, reward) in scores(cfg, ctrls).items():
            if c == "nominal":
                out[i].update(nominal_reward=float(reward), nominal_mae=float(e.mean()))
            else:
                out[i].update({f"line:{c}": float(e.mean()), f"s2:{c}": float(e[1]) if len(e) > 1 else float("nan")})
    return out


def _score_all(cases: list[str], points: list[dict], jobs: int, chunk: int = 8) -> list[dict]:
    """:func:`score_points` over ``jobs`` processes in chunks of ``chunk`` designs, with a progress bar."""
    from tqdm import tqdm

    parts = [points[i:i + chunk] for i in range(0, len(points), chunk)]
    bar = tqdm(total=len(points), desc=f"nominal + {len(cases)} case(s)", unit="design", file=sys.stderr)
    if jobs == 1:
        done = []
        for part in parts:
            done.append(score_points(cases, part))
            bar.update(len(part))
    else:
        with ProcessPoolExecutor(jobs) as pool:
            futures = [pool.submit(score_points, cases, part) for part in parts]
            for f in futures:
                f.add_done_callback(lambda f: bar.update(len(f.result())))
            done = [f.result() for f in futures]
    bar.close()
    return [row for part in done for row in part]


def in_corner(row: dict, ref: dict, key: str = "line_mae") -> bool:
    """At or above ``ref``'s nominal reward and at or below its ``key``, one of them strictly."""
    ge = row["nominal_reward"] >= ref["nominal_reward"] and row[key] <= ref[key]
    return ge and (row["nominal_reward"] > ref["nominal_reward"] or row[key] < ref[key])


def pareto_front(rows: list[dict], key: str = "line_mae") -> list[int]:
    """Indices of the rows no other row beats on both (higher ``nominal_reward``, lower ``key``),
    in order of the nominal reward."""
    front = [i for i, a in enumerate(rows) if not any(in_corner(b, a, key) for j, b in enumerate(rows) if j != i)]
    return sorted(front, key=lambda i: rows[i]["nominal_reward"])


def learner_rows(runs: list[Path], cases: list[str]) -> list[dict]:
    """The last and selected models of each run, from its ``final_scores.json``."""
    rows = []
    for run in runs:
        path = run / "final_scores.json"
        if not path.exists():
            raise SystemExit(f"--runs {run}: no final_scores.json (the run has not finished its final evaluation)")
        fs = json.loads(path.read_text())
        for c in ("nominal", *cases):
            if c not in fs:
                raise SystemExit(f"--runs {run}: no {c} case in its final_eval.cases")
        for model in ("last", "best"):
            nom = fs["nominal"]["models"][model]["summary"]
            row = {"controller": f"{run.name} ({model})", "family": f"learner {model}",
                   "nominal_reward": float(nom["episode_reward"]["mean"]), "nominal_mae": float(nom["tension_mae"]["mean"])}
            for c in cases:
                s = fs[c]["models"][model]["summary"]
                row[f"line:{c}"] = float(s["tension_mae"]["mean"])
                row[f"s2:{c}"] = float(s.get("tension_mae_s2", {"mean": float("nan")})["mean"])
            rows.append(row)
    return rows


def case_rows(rows: list[dict], case: str) -> list[dict]:
    """One flat row per design for ``case`` (``line_mae``, ``s2_mae``), its front and corner marked."""
    flat = [{**{k: v for k, v in r.items() if ":" not in k}, "case": case, "line_mae": r[f"line:{case}"],
             "s2_mae": r[f"s2:{case}"]} for r in rows]
    ref = flat[0]
    linear = [i for i, r in enumerate(flat) if r["family"] in LINEAR]
    front = {linear[j] for j in pareto_front([flat[i] for i in linear])}
    for i, r in enumerate(flat):
        r["front"] = i in front if r["family"] in LINEAR else None
        r["corner"] = in_corner(r, ref)
    return flat


def _describe(r: dict) -> str:
    if r["family"] == "lqr_reward_v":
        return f"lqr_reward, w_v x{r['reward_velocity']:g}"
    if r["family"] in ("tuned", "lqr", "lqr_ema"):
        return (f"lqr{'_ema' if r['augment_ema'] else ''} q_tension={r['q_tension']:g} q_velocity={r['q_velocity']:g} "
                f"r={r['r']:g}" + (" (tuned)" if r["family"] == "tuned" else ""))
    return r["controller"]


def draw(per_case: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(per_case)
    cols = min(n, 4)
    nrows = (n + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(max(4.2 * cols, 7.0), 3.4 * nrows + 0.6), squeeze=False)
    for ax, (case, rows) in zip(axes.flat, per_case.items(), strict=False):
        ref = rows[0]
        lo_x = ref["nominal_reward"] - 0.004
        grid = [r for r in rows if r["family"] in ("lqr", "lqr_ema") and r["nominal_reward"] >= lo_x]
        ax.scatter([r["nominal_reward"] for r in grid], [r["line_mae"] for r in grid], s=8, c="0.75", label="LQR weight grid")
        front = sorted((r for r in rows if r["front"] and r["nominal_reward"] >= lo_x), key=lambda r: r["nominal_reward"])
        ax.plot([r["nominal_reward"] for r in front], [r["line_mae"] for r in front], "-", c="0.3", lw=1,
                label="the linear designs' front")
        rv = [r for r in rows if r["family"] == "lqr_reward_v" and r["nominal_reward"] >= lo_x]
        ax.plot([r["nominal_reward"] for r in rv], [r["line_mae"] for r in rv], "s-", c="C2", ms=3, lw=0.8,
                label="lqr_reward, w_v scaled")
        for fam, m in (("learner last", "o"), ("learner best", "x")):
            pts = [r for r in rows if r["family"] == fam]
            if pts:
                ax.scatter([r["nominal_reward"] for r in pts], [r["line_mae"] for r in pts], marker=m, c="C0", s=22,
                           label=fam.replace("learner", "learners:"))
        ax.scatter([ref["nominal_reward"]], [ref["line_mae"]], marker="*", s=120, c="C3", zorder=5, label="tuned LQR")
        ax.axvline(ref["nominal_reward"], c="C3", lw=0.6, ls=":")
        ax.axhline(ref["line_mae"], c="C3", lw=0.6, ls=":")
        shown = [r for r in rows if r["nominal_reward"] >= lo_x]
        ys = [r["line_mae"] for r in shown]
        span = max(ys) - min(ys) or abs(ref["line_mae"]) * 1e-3
        ax.set_ylim(min(ys) - 0.05 * span, min(max(ys), ref["line_mae"] + 0.5 * span) + 0.05 * span)
        ax.set_xlim(lo_x, max(r["nominal_reward"] for r in shown) + 0.0005)
        ax.set_title(case, fontsize=9)
        ax.set_xlabel("nominal episode reward", fontsize=8)
        ax.set_ylabel("line MAE (N)", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6, loc="best")
    fig.suptitle("items 3 and 4 together ask for the lower right of the tuned LQR (star)", fontsize=9)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp" + path.suffix)
    fig.savefig(tmp, dpi=140)
    tmp.replace(path)


def read_csv(path: Path) -> dict[str, list[dict]]:
    """A ``--csv`` file back as :func:`draw`'s input (one list of rows per case, the tuned LQR first)."""
    import csv

    per_case: dict[str, list[dict]] = {}
    with path.open() as f:
        for r in csv.DictReader(f):
            row = {k: v for k, v in r.items()}
            for k in ("nominal_reward", "nominal_mae", "line_mae", "s2_mae"):
                row[k] = float(row[k])
            row["front"] = row["front"] == "True"
            row["corner"] = row["corner"] == "True"
            per_case.setdefault(row["case"], []).append(row)
    if not per_case or any(rows[0]["family"] != "tuned" for rows in per_case.values()):
        raise SystemExit(f"--replot {path}: not a tools/trade_front.py --csv file")
    return per_case


def main(argv: list[str] | None = None) -> None:
    from plan_track import tuned_lqr_weights

    from r2r_toolkit.config import group_options

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="mismatch_ea_high", help="comma-separated conf/case names whose line MAE is scored")
    p.add_argument("--q-tension", default="2500,5000,7000,10000,14000,20000,40000", help="comma-separated values")
    p.add_argument("--q-velocity", default="0.25,0.5,1,2,4", help="comma-separated values")
    p.add_argument("--r", default="0.03,0.05,0.07,0.1,0.14,0.2", help="comma-separated values")
    p.add_argument("--ema", default="both", choices=("false", "true", "both"),
                   help="LQR grid's design model: plain (false), EMA-augmented (true) or both (default)")
    p.add_argument("--reward-velocity", default="1,16,32,48,64,80,96,128",
                   help="comma-separated multipliers of the reward's w_v in the reward-weighted LQR's design")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--runs", nargs="*", type=Path, default=[], help="r2r train run folders to place beside them")
    p.add_argument("--csv", type=Path, help="write one row per design and case here")
    p.add_argument("--figure", type=Path, help="draw one panel per case here (png)")
    p.add_argument("--replot", type=Path, help="draw --figure from an earlier --csv file, scoring nothing")
    a = p.parse_args(argv)
    if a.replot:
        if not a.figure:
            raise SystemExit("--replot needs --figure")
        if not a.replot.exists():
            raise SystemExit(f"--replot {a.replot}: no such file")
        draw(read_csv(a.replot), a.figure)
        print(f"wrote {a.figure}")
        return
    cases = [c for c in a.cases.split(",") if c]
    valid = group_options("case")
    for c in cases:
        if c not in valid or c == "nominal":
            raise SystemExit(f"--cases={a.cases!r}: {c!r} must be a conf/case other than nominal")
    if not cases:
        raise SystemExit(f"--cases={a.cases!r}: must name at least one conf/case")
    if a.jobs < 1:
        raise SystemExit(f"--jobs={a.jobs}: must be an integer >= 1")
    qt, qv, rr = _floats(a.q_tension, "--q-tension"), _floats(a.q_velocity, "--q-velocity"), _floats(a.r, "--r")
    rv = _floats(a.reward_velocity, "--reward-velocity")
    learners = learner_rows(a.runs, cases)  # before the scoring: a bad run folder fails at once
    tuned = tuned_lqr_weights()
    emas = {"false": [False], "true": [True], "both": [False, True]}[a.ema]
    points = [{"controller": "lqr", "family": "tuned", "augment_ema": False, **tuned}]
    points += [{"controller": "lqr", "family": f"lqr{'_ema' if e else ''}", "augment_ema": e,
                "q_tension": t, "q_velocity": v, "r": r}
               for e in emas for t in qt for v in qv for r in rr
               if e or (t, v, r) != (tuned["q_tension"], tuned["q_velocity"], tuned["r"])]
    points += [{"controller": "lqr_reward", "family": "lqr_reward_v", "reward_velocity": m} for m in rv]
    points += [{"controller": "mpc", "family": "named", "named": "mpc"}]
    rows = _score_all(cases, points, a.jobs) + learners
    n_linear = sum(r["family"] in LINEAR for r in rows)
    ref = rows[0]
    print(f"{n_linear} linear designs ({len(points) - 1 - len(rv)} LQR weightings, {len(rv)} reward-weighted LQRs), "
          f"the MPC and {len(learners)} learner models; tuned LQR: nominal reward {ref['nominal_reward']:.6f}")
    per_case = {c: case_rows(rows, c) for c in cases}
    for c, flat in per_case.items():
        print(f"\n{c}: tuned LQR line MAE {flat[0]['line_mae']:.5f} N. The linear designs' Pareto front:\n")
        print("| design | nominal reward | nominal MAE (N) | line MAE (N) | section 2 (N) |")
        print("|---|---|---|---|---|")
        for r in sorted((r for r in flat if r["front"]), key=lambda r: r["nominal_reward"]):
            print(f"| {_describe(r)} | {r['nominal_reward']:.6f} | {r['nominal_mae']:.5f} | {r['line_mae']:.5f} | {r['s2_mae']:.4f} |")
        corner = [r for r in flat if r["corner"] and r["family"] in LINEAR]
        print(f"\nlinear designs in its corner (nominal reward >= {ref['nominal_reward']:.6f}, line MAE <= "
              f"{flat[0]['line_mae']:.5f} N, one strictly): {len(corner)} of {n_linear}")
    print("\n| design | nominal reward | " + " | ".join(f"{c} line MAE against the LQR" for c in cases)
          + " | in the corner on every case |")
    print("|---|---|" + "---|" * (len(cases) + 1))
    everywhere = 0
    for i, r in enumerate(rows):
        every = all(per_case[c][i]["corner"] for c in cases)
        everywhere += every and r["family"] in LINEAR
        if r["family"] in ("lqr_reward_v", "named", "tuned", "learner last", "learner best") or every:
            cells = " | ".join(f"{100 * (per_case[c][i]['line_mae'] / per_case[c][0]['line_mae'] - 1):+.3f} %" for c in cases)
            print(f"| {_describe(r)} | {r['nominal_reward']:.6f} | {cells} | {'yes' if every else 'no'} |")
    print(f"\nlinear designs in the corner on all {len(cases)} case(s): {everywhere} of {n_linear}")
    if a.csv:
        import csv

        tmp = a.csv.with_suffix(".tmp")
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            for flat in per_case.values():
                w.writerows(flat)
        tmp.replace(a.csv)
        print(f"wrote {a.csv}")
    if a.figure:
        draw(per_case, a.figure)
        print(f"wrote {a.figure}")


if __name__ == "__main__":
    main()
