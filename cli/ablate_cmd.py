"""``r2r ablate`` (curriculum x seed sweep through Hydra's multirun) and ``r2r report``."""

from __future__ import annotations

import json
import os
import traceback
from pathlib import Path
from typing import Any, Sequence

from omegaconf import OmegaConf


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


def _atomic_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2))
    os.replace(tmp, path)


def ablate_job(cfg: Any) -> str:
    """One sweep job: skip a finished run, resume an interrupted one, record a failure.

    Returns ``"skipped"``, ``"done"`` or ``"failed"``; a failure never raises, so the other
    runs of the sweep go on.
    """
    from hydra.core.hydra_config import HydraConfig

    from r2r_toolkit.training.checkpoint import latest_checkpoint
    from r2r_toolkit.training.sac import train

    out = Path(HydraConfig.get().runtime.output_dir)
    label = f"{cfg.curriculum.name} seed {cfg.seed}"
    if (out / "summary.json").is_file():
        print(f"[skip] {label}: finished in {out}", flush=True)
        return "skipped"
    (out / "failed.json").unlink(missing_ok=True)
    try:
        if latest_checkpoint(out) is not None:
            print(f"[resume] {label} from {out}", flush=True)
            train(OmegaConf.merge(cfg, {"resume": str(out)}))
        else:
            train(cfg, run_dir=str(out))
        return "done"
    except KeyboardInterrupt:
        raise
    except Exception as err:  # one failed run does not sink the sweep
        out.mkdir(parents=True, exist_ok=True)
        _atomic_json(out / "failed.json", {"run": label, "error": f"{type(err).__name__}: {err}",
                                           "traceback": traceback.format_exc()})
        print(f"[failed] {label}: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''} "
              f"(details in {out / 'failed.json'})", flush=True)
        return "failed"


def ablate_dir(overrides: Sequence[str]) -> Path:
    """The sweep folder the overrides lead to (sweep values left out: they do not change it)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from r2r_toolkit.config import compose

    parsed = OverridesParser.create().parse_overrides([o for o in overrides if not o.startswith("-")])
    plain = [o.input_line for o in parsed if not o.is_sweep_override() and not o.key_or_group.startswith("hydra")]
    return Path(str(compose("ablate", plain).ablate_dir))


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
    index = build_report(paths, Path(cfg.out), paper_numbers(cfg), baselines=list(cfg.baselines),
                         evaluate_missing=bool(cfg.evaluate_missing),
                         baseline_overrides=list(cfg.baseline_overrides), main_curriculum=str(cfg.main_curriculum),
                         episode=int(cfg.episode))
    print(f"report written to {index}", flush=True)
    return index
