"""Run a toolkit command as a real ``@hydra.main`` application (multirun and launchers work).

Before handing over to Hydra, the overrides are checked: an unknown group choice or key, or a
value that the plant/task/case dataclasses refuse, ends the command with one line on stderr and
exit code 2 (``R2R_DEBUG=1`` shows the traceback).
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable, Sequence

import typer
from r2r_cli.checks import check_command

from r2r_toolkit.config import ConfigError, compose, config_dir, group_options, validate

EXIT_USAGE = 2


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


def _groups() -> list[str]:
    return sorted(p.name for p in config_dir().iterdir() if p.is_dir() and not p.name.startswith("_"))


def check_overrides(config_name: str, overrides: Sequence[str], multirun: bool) -> bool:
    """Validate group choices of every override, then (single run) compose and validate.

    Returns whether the config was validated here (a single run), so the job need not again.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    hydra_flags = [o for o in overrides if o.startswith("-")]
    plain = [o for o in overrides if not o.startswith("-")]
    try:
        parsed = OverridesParser.create().parse_overrides(plain)
    except Exception as err:  # Hydra's parser errors are multi-line
        fail(f"bad override: {str(err).splitlines()[0]}")
    groups = _groups()
    for ov in parsed:
        key = ov.key_or_group
        if key in groups and not ov.is_delete():
            values = list(ov.sweep_string_iterator()) if ov.is_sweep_override() else [ov.get_value_element_as_str()]
            valid = group_options(key)
            for value in values:
                if value not in valid:
                    fail(f"{key}={value}: unknown choice; valid: {', '.join(valid)}")
    if multirun or hydra_flags:
        return False
    try:
        cfg = compose(config_name, [o for o in plain if not o.startswith("hydra.")])
    except Exception as err:
        fail(str(err).strip().splitlines()[0])
    try:
        validate(cfg)
        check_command(config_name, cfg)
    except ConfigError as err:
        fail(str(err))
    return True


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
