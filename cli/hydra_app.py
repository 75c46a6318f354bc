"""Run a toolkit command as a real ``@hydra.main`` application (multirun and launchers work).

Before handing over to Hydra, the overrides are checked, every run of a multirun sweep too: an
unknown group choice (``hydra/launcher`` included) or key, a value of the wrong type, or a value
that the plant/task/case dataclasses or the command's checks (:mod:`r2r_cli.checks`) refuse ends
the command with one line on stderr and exit code 2 before any run starts (``R2R_DEBUG=1``
shows the traceback).
"""

from __future__ import annotations

import math
import os
import sys
from functools import lru_cache
from typing import Any, Callable, Sequence

import typer
from r2r_cli.checks import check_choices, check_command, check_value_types

from r2r_toolkit.config import ConfigError, compose, config_dir, validate

EXIT_USAGE = 2
#: a multirun's sweep is composed and checked run by run up to this many runs (a larger one:
#: each swept value once, the others at their first value, this many runs at most; the jobs
#: check the rest)
MAX_CHECKED_RUNS = 32


def fail(message: str) -> None:
    """Print ``error: <message>`` (one line) and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise SystemExit(EXIT_USAGE)


def locked(command: str, folder: Callable[[Any], Any], task: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """``task`` run while holding the lock of the folder ``folder(cfg)`` (one writer per folder)."""
    from r2r_toolkit.runlock import run_lock

    def run(cfg: Any) -> Any:
        with run_lock(folder(cfg), command):
            return task(cfg)

    return run


def hydra_output_dir(_cfg: Any = None) -> str:
    """The running Hydra job's output folder."""
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.output_dir


def parse_overrides(overrides: Sequence[str]) -> list:
    """Hydra's parsed overrides, or a one-line ConfigError (its parser's errors are multi-line)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except Exception as err:
        raise ConfigError(f"bad override: {str(err).splitlines()[0]}") from None


def sweep_runs(parsed: Sequence[Any]) -> tuple[list[list[str]], bool]:
    """The override lists of a sweep's runs (as Hydra's basic sweeper expands them), and whether
    they are all of them (at most :data:`MAX_CHECKED_RUNS` runs are returned)."""
    import itertools

    options = []
    for ov in parsed:
        key = ov.get_key_element()
        values = list(ov.sweep_string_iterator()) if ov.is_sweep_override() else [ov.get_value_element_as_str()]
        options.append([f"{key}={v}" for v in values] if not ov.is_delete() else [ov.input_line])
    total = math.prod(len(o) for o in options)
    if total <= MAX_CHECKED_RUNS:
        return [list(run) for run in itertools.product(*options)], True
    firsts = [o[0] for o in options]
    runs = [firsts[:i] + [v] + firsts[i + 1:] for i, o in enumerate(options) for v in o[1:]]
    return ([firsts] + runs)[:MAX_CHECKED_RUNS], False


@lru_cache(maxsize=16)
def _defaults(config_name: str, chosen: tuple) -> Any:
    """The config composed with only the group choices ``chosen``: the defaults of its keys."""
    return compose(config_name, list(chosen))


def check_run(config_name: str, overrides: Sequence[str], defaults: Callable[[list[str]], Any]) -> None:
    """Compose one run and check it as its job would (one-line ConfigError)."""
    from omegaconf import open_dict

    parsed = parse_overrides(overrides)
    cfg = compose(config_name, list(overrides), return_hydra_config=True)
    choices = dict(cfg.hydra.runtime.choices)
    with open_dict(cfg):
        del cfg["hydra"]
    check_value_types(config_name, parsed, cfg, defaults)
    validate(cfg)
    check_command(config_name, cfg, choices)


def check_overrides(config_name: str, overrides: Sequence[str], multirun: bool) -> bool:
    """Validate group choices of every override, then compose and validate every run.

    A multirun's runs are each composed and checked too (:func:`sweep_runs`), so a bad value or
    launcher is refused before the first run starts. Returns whether every run was validated
    here, so the jobs need not again.
    """
    hydra_flags = [o for o in overrides if o.startswith("-")]
    plain = [o for o in overrides if not o.startswith("-")]
    try:
        parsed = parse_overrides(plain)
        check_choices(parsed)
        if hydra_flags:
            return False
        mine = [p for p in parsed if not p.key_or_group.startswith("hydra.")]
        try:
            runs, complete = sweep_runs(mine) if multirun else ([[p.input_line for p in mine]], True)
        except Exception:  # a sweep Hydra expands but this check cannot (a glob): left to the jobs
            return False
        for run in runs:
            check_run(config_name, run, lambda ovs: _defaults(config_name, tuple(ovs)))
    except ConfigError as err:
        if os.environ.get("R2R_DEBUG"):
            raise
        fail(str(err))
    return complete


def _one_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def run_hydra(config_name: str, task: Callable[[Any], Any], overrides: Sequence[str],
              multirun: bool = False, prog: str = "r2r") -> None:
    """Run ``task(cfg)`` under ``@hydra.main`` with ``overrides`` (``-m`` for multirun)."""
    import hydra

    overrides = list(overrides)
    checked = check_overrides(config_name, overrides, multirun)  # a single run: validated once, here

    @hydra.main(config_path=str(config_dir()), config_name=config_name, version_base="1.3")
    def _app(cfg) -> Any:
        try:
            if not checked:  # each job of a multirun is checked in the job
                validate(cfg)
                check_command(config_name, cfg)
            return task(cfg)
        except ConfigError as err:
            if os.environ.get("R2R_DEBUG"):
                raise
            fail(str(err))
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as err:  # not a bad input: still one line, not Hydra's traceback
            if os.environ.get("R2R_DEBUG"):
                raise
            typer.echo(f"error: {type(err).__name__}: {_one_line(err)} (R2R_DEBUG=1 shows the traceback)", err=True)
            raise SystemExit(1) from None

    argv = sys.argv
    sys.argv = [prog] + (["--multirun"] if multirun else []) + overrides
    try:
        _app()
    finally:
        sys.argv = argv
