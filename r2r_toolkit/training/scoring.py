"""Final scores of a training run on the test cases, through the evaluation harness.

The run's learner (:mod:`r2r_toolkit.training.learners`) names the controller and the model file
(best, else last; or ``model="last"``), and the model is scored exactly as ``r2r eval
controller=<its controller> checkpoint=<run dir> case=<case>`` would score it: the harness's
seeded rollouts and metrics on the run's own plant and task. Result files go to
``<run dir>/final_eval/<case>/``; results are labelled ``sac`` (the learned policy) whatever the learner.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence

from omegaconf import OmegaConf


def case_node(name: str):
    """``conf/case/<name>.yaml`` as ``r2r eval case=<name>`` composes it: its ``defaults`` (a
    mismatch case extends ``step``, the load disturbance ``nominal``) merged under it."""
    from r2r_toolkit.config import ConfigError, compose, group_options

    if name not in group_options("case"):
        raise ConfigError(f"final_eval.cases={name}: unknown case; valid: {', '.join(group_options('case'))}")
    return compose("eval", [f"case={name}"]).case


def _score_case(run_dir: Path, cfg: Any, case: str, n_episodes: Optional[int], models: dict[str, tuple[str, Path]],
                baselines: Sequence[str] = ()) -> tuple[Any, dict]:
    """One evaluation of ``case`` on the run's plant and task: each model file of ``models``
    (``{label: (conf/controller entry, file)}``) and each baseline, the same seeded episodes for
    all; results written to ``<run dir>/final_eval/<case>/`` and the table printed.

    Returns
    -------
    (Evaluation, dict)
        The harness's evaluation and the files it wrote.
    """
    from r2r_toolkit.controllers.factory import load_controller_node
    from r2r_toolkit.evaluation import evaluate
    from r2r_toolkit.evaluation.results import format_table, write_results

    root = OmegaConf.create({"plant": OmegaConf.to_container(cfg.plant, resolve=True),
                             "task": OmegaConf.to_container(cfg.task, resolve=True),
                             "case": case_node(case), "checkpoint": None, "controllers": None})
    if n_episodes is not None:
        root.case.n_episodes = int(n_episodes)
    nodes = {}
    for label, (controller, checkpoint) in models.items():
        root.checkpoint = str(checkpoint)
        nodes[label] = OmegaConf.create(OmegaConf.to_container(load_controller_node(root, controller), resolve=True))
    for b in baselines:
        nodes[b] = load_controller_node(root, b)
    ev = evaluate(root, names=list(nodes), nodes=nodes)
    written = write_results(ev, Path(run_dir) / "final_eval" / case, OmegaConf.to_yaml(root, resolve=True))
    print(format_table(ev), flush=True)
    return ev, {k: str(v) for k, v in written.items()}


def _error(err: Exception) -> dict[str, str]:
    return {"error": f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"}


def score_model(run_dir: Path, cfg: Any, cases: Sequence[str], controller: str, checkpoint: Path,
                n_episodes: Optional[int] = None) -> dict[str, Any]:
    """Score the model file ``checkpoint`` with ``conf/controller/<controller>`` on each case.

    Returns
    -------
    dict
        ``{case: {"model": path, "summary": {metric: {mean, std, n}}, "files": {...}}}``, or
        ``{case: {"error": message}}`` for a case the harness could not score.
    """
    out: dict[str, Any] = {}
    for case in cases:
        try:
            ev, files = _score_case(run_dir, cfg, case, n_episodes, {"sac": (controller, Path(checkpoint))})
            out[case] = {"model": str(checkpoint), "summary": ev.summary["sac"], "files": files}
        except Exception as err:  # a run's artefacts stay valid; the error is recorded
            out[case] = _error(err)
    return out


def model_labels(label: str = "sac") -> dict[str, str]:
    """How the final table labels each model of a run whose learner labels its models ``label``."""
    return {"best": label, "last": f"{label}_last"}


#: the SAC learners' labels
MODEL_LABELS = model_labels("sac")


def final_scores(run_dir: Path, cfg: Any) -> dict[str, Any]:
    """The run's final scores as its ``final_eval`` asks: each of ``final_eval.models`` (best,
    last) and each of ``final_eval.baselines`` (e.g. LQR, MPC) on each of ``final_eval.cases``,
    all in one evaluation per case (the same seeded episodes for every controller).

    Returns
    -------
    dict
        ``{case: {"model": best model file, "summary": the best model's metrics, "models":
        {best|last: {"model", "summary"}}, "baselines": {name: summary}, "files": {...}}}``,
        ``{case: {"error": message}}`` where a case could not be scored. Where the run's curve
        carries the baselines, :func:`~r2r_toolkit.training.baselines.curve_holds` of it goes to
        ``<run dir>/curve_check.json`` (and is printed).
    """
    from r2r_toolkit.training.learners import learner_for

    fe = cfg.final_eval
    learner = learner_for(cfg.algo)
    models = [str(m) for m in (fe.get("models") or ["best"])]
    baselines = [str(b) for b in (fe.get("baselines") or [])]
    n = fe.get("n_episodes")
    labels = model_labels(getattr(learner, "model_label", "sac"))
    out: dict[str, Any] = {}
    for case in [str(c) for c in fe.cases]:
        try:
            files = {m: learner.evaluation(run_dir, m) for m in models}
            ev, written = _score_case(run_dir, cfg, case, None if n is None else int(n),
                                      {labels[m]: files[m] for m in models}, baselines)
            scored = {m: {"model": str(files[m][1]), "summary": ev.summary[labels[m]]} for m in models}
            out[case] = {**scored[models[0]], "models": scored,
                         "baselines": {b: ev.summary[b] for b in baselines}, "files": written}
        except Exception as err:  # a run's artefacts stay valid; the error is recorded
            out[case] = _error(err)
    curve = _curve_check(learner, run_dir)
    if curve is not None:
        from r2r_toolkit.training.checkpoint import atomic_write_json

        atomic_write_json(Path(run_dir) / "curve_check.json", curve)
    return out


def _curve_check(learner: Any, run_dir: Path) -> Optional[dict]:
    """:func:`curve_holds` of the run's curve, where it carries the baselines' columns."""
    from r2r_toolkit.training.baselines import curve_holds

    try:
        df = learner.read_curve(run_dir)
    except Exception:
        return None
    if df is None or "lqr_eval_reward" not in getattr(df, "columns", []):
        return None
    res = curve_holds(df.to_dict("records"))
    verdict = {True: "holds", False: "falls below the feed-forward", None: "never reached the LQR"}[res["holds"]]
    print(f"learning curve on the selection episodes: reached the LQR at {res['reached_at']}; "
          f"lowest evaluation after {res['worst_after']} (feed-forward {res['floor_at_worst']}): {verdict}", flush=True)
    return res
