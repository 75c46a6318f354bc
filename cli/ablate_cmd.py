"""``r2r ablate`` (an ablation's variants x seeds through Hydra) and ``r2r report``."""

from __future__ import annotations

import json
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

from omegaconf import OmegaConf

from r2r_toolkit.training.checkpoint import atomic_write_json


def paper_numbers(cfg: Any = None) -> dict:
    """The paper's Tables 2-4 as data: case configs' ``paper:`` blocks and ``conf/report.yaml``."""
    from r2r_toolkit.config import config_dir

    out = {}
    for case in ("nominal", "step"):
        node = OmegaConf.load(config_dir() / "case" / f"{case}.yaml")
        if node.get("paper") is not None:
            out[case] = OmegaConf.to_container(node.paper, resolve=True)
    rep = cfg if cfg is not None and "paper_ablation" in cfg else OmegaConf.load(config_dir() / "report.yaml")
    out["ablation"] = OmegaConf.to_container(rep.paper_ablation, resolve=True)
    return out


def ablate_job(cfg: Any) -> str:
    """One sweep job of any learner: skip a finished run, resume an interrupted one, record a failure.

    The run's learner (``algo._target_``) trains it, says whether it has a checkpoint to resume
    from and scores it on ``final_eval.cases``. Returns ``"skipped"``, ``"done"`` or ``"failed"``;
    a failure never raises, so the other runs of the sweep go on.
    """
    from hydra.core.hydra_config import HydraConfig

    from r2r_toolkit.training.learners import learner_for

    out = Path(HydraConfig.get().runtime.output_dir)
    label = f"{cfg.curriculum.name} seed {cfg.seed}"
    if (out / "summary.json").is_file():
        print(f"[skip] {label}: finished in {out}", flush=True)
        return "skipped"
    (out / "failed.json").unlink(missing_ok=True)
    try:
        learner = learner_for(cfg.algo)
        if learner.resume_point(out) is not None:
            print(f"[resume] {label} from {out}", flush=True)
            learner.train(OmegaConf.merge(cfg, {"resume": str(out)}), run_dir=str(out))
        else:
            learner.train(cfg, run_dir=str(out))
        return "done"
    except KeyboardInterrupt:
        raise
    except Exception as err:  # one failed run does not sink the sweep
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "failed.json", {"run": label, "error": f"{type(err).__name__}: {err}",
                                           "traceback": traceback.format_exc()})
        print(f"[failed] {label}: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''} "
              f"(details in {out / 'failed.json'})", flush=True)
        return "failed"


ABLATION_SEEDS = [42, 43, 44]


def ablate_lockstep_job(cfg: Any) -> list[str]:
    """A lockstep learner's sweep job (``r2r ablate algo=fast_sac``): every curriculum x seed
    trained in one process, then each member's best model scored on the test cases like every
    other controller.

    Rerunning skips the training when it finished (resumes it from its last checkpoint
    otherwise) and scores only the members not yet scored.
    """
    from hydra.core.hydra_config import HydraConfig

    from r2r_toolkit.training.learners import learner_for

    learner = learner_for(cfg.algo)
    out = Path(HydraConfig.get().runtime.output_dir)
    seeds = [int(s) for s in (cfg.algo.get("seeds") or ABLATION_SEEDS)]
    curricula = [str(c) for c in (cfg.algo.get("curricula") or [cfg.curriculum.name])]
    cfg = OmegaConf.merge(cfg, {"algo": {"seeds": seeds, "curricula": curricula}})
    lock = out / f"{cfg.algo.name}_lockstep"
    if (lock / "summary.json").is_file():
        print(f"[skip] lockstep training finished in {lock}", flush=True)
    elif learner.resume_point(lock) is not None:
        learner.train_members(OmegaConf.merge(cfg, {"resume": str(lock)}), str(lock))
    else:
        learner.train_members(cfg, str(lock))
    return learner.score_members(cfg, lock)  # prints one status line per member


@dataclass
class AblationJob:
    """One call of Hydra: a variant's overrides (multirun over seeds, or one lockstep job)."""

    variant: str
    overrides: list[str]
    multirun: bool
    fast: bool  # a lockstep learner's job (:func:`ablate_lockstep_job`), else :func:`ablate_job`


@dataclass
class AblationPlan:
    """What ``r2r ablate`` runs: the ablation's variants x seeds, as Hydra jobs."""

    name: str
    description: str
    folder: Path
    seeds: list[int]
    variants: dict[str, list[str]]
    base: list[str]
    jobs: list[AblationJob] = field(default_factory=list)
    all_variants: dict[str, list[str]] = field(default_factory=dict)

    def record(self) -> dict:
        """``ablation.json``: every variant of the ablation (also those this call leaves out)."""
        return {"ablation": self.name, "description": self.description, "seeds": self.seeds,
                "base": self.base, "variants": self.all_variants or self.variants}


def _parse(overrides: Sequence[str]):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_overrides(list(overrides))


def _values(ov) -> list[str]:
    return list(ov.sweep_string_iterator()) if ov.is_sweep_override() else [ov.get_value_element_as_str()]


def _seed(text: str) -> Any:
    """A ``seed=`` value of the command line: its integer, else the text (refused by check_seeds)."""
    try:
        return int(text)
    except ValueError:
        return text


def ablation_plan(overrides: Sequence[str]) -> AblationPlan:
    """Turn an ``r2r ablate`` command line into Hydra jobs.

    The ablation (``ablation=<name>``, conf/ablation/) names its variants (each a list of
    overrides), the seeds and the overrides common to all (``base``). The command line's own
    overrides apply to every job, after the variant's; ``seed=...`` (or ``algo.seeds=[...]``)
    replaces the ablation's seeds, and a variant that sets a key the command line sets to another
    value is left out (``curriculum=vanilla`` keeps only the ablation's vanilla variant). With a
    lockstep learner (fast_sac, residual_sac) whose members pay in one process a variant's seeds
    train in lockstep in one job (one job for all variants when they differ only in the
    curriculum), else one job per seed; any other learner's variant is a multirun over seeds.
    """
    from r2r_toolkit.config import ConfigError, compose

    user = [o for o in overrides if not o.startswith("-")]
    try:
        parsed = _parse(user)
    except Exception as err:  # Hydra's parser errors are multi-line
        raise ConfigError(f"bad override: {str(err).splitlines()[0]}") from None
    # hydra/launcher=... stays in: composing it refuses an unknown or uninstalled launcher now
    plain = [o.input_line for o in parsed if not o.is_sweep_override() and not o.key_or_group.startswith("hydra.")]
    from r2r_cli.checks import check_choices, check_seeds, check_value_types

    check_choices(parsed)  # every group choice, those of a sweep (curriculum=three_phase,nope) too
    cfg = compose("ablate", plain)
    check_value_types("ablate", [o for o in parsed if not o.is_sweep_override()], cfg)
    ab = cfg.ablation
    user_keys = {o.key_or_group: o for o in parsed}
    seeds = check_seeds("ablation.seeds", ab.seeds) if ab.seeds else []
    rest = list(user)
    if "seed" in user_keys:
        seeds = check_seeds("seed", [_seed(v) for v in _values(user_keys["seed"])], each="seed")
        rest = [o for o, p in zip(user, parsed, strict=True) if p.key_or_group != "seed"]
        user_keys.pop("seed")  # consumed: the plan sets the seeds
    elif cfg.algo.get("seeds"):
        seeds = check_seeds("algo.seeds", cfg.algo.seeds)
    if not seeds:
        raise ConfigError("ablation.seeds=[]: give at least one seed")
    variants: dict[str, list[str]] = {}
    variant_keys = {v.key_or_group for ovs in ab.variants.values() for v in _parse([str(o) for o in ovs])}
    for name, ovs in ab.variants.items():
        ovs = [str(o) for o in ovs]
        clash = False
        for v in _parse(ovs):
            u = user_keys.get(v.key_or_group)
            if u is not None and not set(_values(v)) <= set(_values(u)):
                clash = True
        if not clash:
            variants[str(name)] = ovs
    # a command-line sweep over a variant key (curriculum=three_phase,vanilla) selects variants: consumed
    swept = {k for k, o in user_keys.items() if o.is_sweep_override() and k in variant_keys}
    rest = [o for o in rest if _parse([o])[0].key_or_group not in swept]
    for k in swept:
        user_keys.pop(k)
    only = cfg.get("only")
    if only is not None:
        if not isinstance(only, str) and not OmegaConf.is_list(only):
            raise ConfigError(f"only={only!r}: must be a variant name or a list of them ({', '.join(ab.variants)})")
        only = [str(o) for o in (only if not isinstance(only, str) else [only])]
        unknown = [o for o in only if o not in ab.variants]
        if unknown:
            raise ConfigError(f"only=[{','.join(only)}]: unknown variant {unknown[0]!r}; variants of ablation={ab.name}: "
                              f"{', '.join(ab.variants)}")
        variants = {k: v for k, v in variants.items() if k in only}
    if not variants:
        raise ConfigError(f"ablation={ab.name}: the command line overrides every variant's own setting; "
                          f"variants: {', '.join(ab.variants)}")
    plan = AblationPlan(str(ab.name), str(ab.get("description", "")), Path(str(cfg.ablate_dir)), seeds,
                        variants, [str(o) for o in ab.base],
                        all_variants={str(k): [str(o) for o in v] for k, v in ab.variants.items()})

    def composed(v_ovs: list[str]):
        return compose("ablate", plan.base + v_ovs + plain)

    def merged(ovs: list[str]) -> list[str]:
        """``ovs`` without the keys the command line sets (and, of a key set twice, the last only),
        then the command line (it wins)."""
        keys = [p.key_or_group for p in _parse(ovs)]
        keep = [o for i, (o, k) in enumerate(zip(ovs, keys, strict=True))
                if k not in user_keys and k not in keys[i + 1:]]
        return keep + rest

    from r2r_cli.train_cmd import validate_any_train

    from r2r_toolkit.config.build import check_name

    check_name("ablation.name", ab.name)
    for name, v in variants.items():  # every member checked now, not after the others trained
        check_name(f"ablation.variants.{name}", name)
        try:
            validate_any_train(compose("ablate", plan.base + v + [o for o in plain if not o.startswith("seed=")]
                                      + [f"seed={seeds[0]}"]))
        except ConfigError as err:
            raise ConfigError(f"variant {name}: {err}") from None
    from r2r_toolkit.training.learners import learner_for

    algos = {name: composed(v).algo for name, v in variants.items()}
    fast = {name: learner_for(a).lockstep for name, a in algos.items()}
    together = {name: learner_for(a).in_one_process(a) for name, a in algos.items()}
    only_curricula = all(len(v) == 1 and v[0].startswith("curriculum=") for v in variants.values())
    seeds_list = "[" + ",".join(str(s) for s in seeds) + "]"
    if all(together.values()) and only_curricula:
        curricula = "[" + ",".join(v[0].split("=", 1)[1] for v in variants.values()) + "]"
        plan.jobs.append(AblationJob("*", merged(plan.base + [f"algo.curricula={curricula}", f"algo.seeds={seeds_list}",
                                                               f"hydra.run.dir={plan.folder}"]), False, True))
        return plan
    for name, v in variants.items():
        mine = [f"ablation_variant={name}"]
        if together[name]:
            mine += [f"algo.seeds={seeds_list}", f"hydra.run.dir={plan.folder / name}"]
            plan.jobs.append(AblationJob(name, merged(plan.base + v + mine), False, True))
        elif fast[name]:  # one run per process (algo.lockstep): a job per seed
            for s in seeds:  # the member's seed and folder win over the command line's seed list
                ovs = [o for o in merged(plan.base + v + mine) if not o.startswith(("algo.seeds=", "hydra.run.dir="))]
                ovs += [f"algo.seeds=[{s}]", f"hydra.run.dir={plan.folder / name / f's{s}'}"]
                plan.jobs.append(AblationJob(name, ovs, False, True))
        else:
            mine += ["seed=" + ",".join(str(s) for s in seeds), f"hydra.sweep.dir={plan.folder}"]
            mine.append(f"hydra.sweep.subdir={name}_s${{seed}}")
            plan.jobs.append(AblationJob(name, merged(plan.base + v + mine), True, False))
    return plan


def failed_members(folder: Path) -> list[str]:
    """``"<run> (<folder>/failed.json)"`` for every member of a sweep folder that failed."""
    out = []
    for f in sorted(folder.glob("*/failed.json")) + sorted(folder.glob("*/*/failed.json")):
        try:
            out.append(f"{json.loads(f.read_text())['run']} ({f})")
        except (OSError, ValueError, KeyError, TypeError):
            out.append(str(f))
    return out


def summarise_variants(folder: Path) -> Optional[str]:
    """The table of every variant of an ablation folder (Markdown; also .tex and .csv), mean ± std
    over seeds, then their IQM and mean with bootstrap intervals beside the baselines
    (:func:`summarise_seed_stats`); None where the folder holds no ``ablation.json``."""
    import pandas as pd

    from r2r_toolkit.reporting import discover
    from r2r_toolkit.reporting.tables import variant_table

    info = _read_ablation(folder)
    if info is None:
        return None
    runs, evals = discover([folder])
    table = variant_table(runs, info)
    stem = f"ablation_{info['ablation']}"
    md = table.to_markdown()
    (folder / f"{stem}.md").write_text(md)
    (folder / f"{stem}.tex").write_text(table.to_latex())
    pd.DataFrame(table.to_records()).to_csv(folder / f"{stem}.csv", index=False)
    try:
        stats = summarise_seed_stats(folder, info, runs, evals)
    except Exception as err:  # the sweep's runs and its table stand: say why the statistics are missing
        stats = f"seed statistics not computed: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}\n"
    return md + ("\n" + stats if stats else "")


def summarise_seed_stats(folder: Path, info: dict, runs: Sequence[Any], evals: Sequence[Any] = (),
                         baselines: Optional[Sequence[str]] = None) -> Optional[str]:
    """IQM and mean over seeds with 95 % bootstrap intervals (rliable) of every variant, the
    baselines (LQR, MPC, PI, feed-forward) scored by the harness on the same episodes beside them.

    Writes ``stats_<ablation>.md|csv`` and ``performance_profile_<ablation>.png|pdf`` into the
    folder and the baselines' evaluations under ``<folder>/baselines/`` (reused when the command
    runs again). A run belongs to the variant its config records (the curriculum, for the runs of
    one lockstep job over curricula). Returns the Markdown, or None where no variant has a score.
    """
    from r2r_toolkit.reporting.stats import BASELINES, group_runs, seed_report

    names = list(info.get("variants") or {})

    def variant(r) -> Optional[str]:
        if r.variant in names:
            return r.variant
        return r.curriculum if r.variant is None and r.curriculum in names else None

    groups = group_runs(runs, variant)
    groups = {n: groups[n] for n in names if n in groups}  # the ablation's order
    absent = [n for n in names if n not in groups]
    report = seed_report(groups, folder, folder, stem=f"stats_{info['ablation']}",
                         figure_stem=f"performance_profile_{info['ablation']}",
                         title=f"Ablation '{info['ablation']}' over seeds: IQM and mean, 95 % bootstrap intervals "
                               "(rliable), baselines on the same episodes",
                         baselines=BASELINES if baselines is None else baselines, baseline_dir=folder / "baselines",
                         evals=evals, notes=[f"no scored run yet: {', '.join(absent)}"] if absent else [])
    if report is None:
        return None
    fig = f"\nPerformance profiles: {report.figures[0]}\n" if report.figures else ""
    return report.markdown + fig


def _read_ablation(folder: Path) -> Optional[dict]:
    try:
        return json.loads((folder / "ablation.json").read_text())
    except (OSError, ValueError):
        return None


def summarise_sweep(folder: Path) -> str:
    """Table 4 of a sweep folder (Markdown), also written there as table4_ablation.{md,tex,csv}."""
    import pandas as pd

    from r2r_toolkit.reporting import ablation_table, discover

    runs, _ = discover([folder])
    table = ablation_table(runs, paper_numbers()["ablation"])
    failed = sorted(folder.glob("*/failed.json"))
    for f in failed:
        table.notes.append(f"failed: {json.loads(f.read_text())['run']} ({f})")
    unfinished = [r for r in runs if not r.finished]
    for r in unfinished:
        table.notes.append(f"unfinished: {r.curriculum} seed {r.seed} ({r.path}); rerun the command to resume")
    md = table.to_markdown()
    (folder / "table4_ablation.md").write_text(md)
    (folder / "table4_ablation.tex").write_text(table.to_latex())
    pd.DataFrame(table.to_records()).to_csv(folder / "table4_ablation.csv", index=False)
    return md


def run_report(cfg: Any) -> Path:
    """Build the report of ``cfg.runs`` into ``cfg.out``."""
    from r2r_toolkit.config import ConfigError
    from r2r_toolkit.reporting import build_report

    paths = [Path(p) for p in (cfg.runs if not isinstance(cfg.runs, str) else [cfg.runs])]
    for p in paths:
        if not p.exists():
            raise ConfigError(f"runs={p}: no such folder")
    from r2r_toolkit.reporting.stats import BASELINES, DEFAULT_REPS, DEFAULT_SEED

    stats = cfg.get("stats") or {}
    stats_baselines = stats.get("baselines", list(BASELINES))
    if isinstance(stats_baselines, str) or not all(isinstance(b, str) for b in stats_baselines):
        raise ConfigError(f"stats.baselines={stats_baselines}: must be a list of controller names")
    reps, seed = stats.get("reps", DEFAULT_REPS), stats.get("seed", DEFAULT_SEED)
    for key, val, least in (("stats.reps", reps, 1), ("stats.seed", seed, 0)):
        if isinstance(val, bool) or not isinstance(val, int) or val < least:
            raise ConfigError(f"{key}={val}: must be an integer >= {least}")
    index = build_report(paths, Path(cfg.out), paper_numbers(cfg), baselines=list(cfg.baselines),
                         evaluate_missing=bool(cfg.evaluate_missing),
                         baseline_overrides=list(cfg.baseline_overrides), main_curriculum=str(cfg.main_curriculum),
                         episode=int(cfg.episode), stats_baselines=list(stats_baselines), stats_reps=int(reps),
                         stats_seed=int(seed))
    print(f"report written to {index}", flush=True)
    return index
