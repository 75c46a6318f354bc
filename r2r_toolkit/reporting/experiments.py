"""Documented experiments as data: ``conf/experiment/<name>.yaml`` manifests and their run folders.

A manifest is one section of ``docs/results.md``: its title and description, the commands that
make its run folders and the tables rendered from those folders
(:mod:`r2r_toolkit.reporting.experiment_tables`). ``r2r reproduce <name>`` runs each command whose
folder lacks its completion marker, then renders the section from the folders.

Manifest schema (YAML; every field is checked and an error is one line naming the field)::

    title: str                     # the section's heading
    description: str               # the paragraph under it (optional)
    seeds: [int, ...]              # optional: a run or table entry holding {seed} is repeated per seed
    runs:                          # one entry per command, in the order they run
      - name: str                  # its folder: <root>/<experiment>/<name>
        command: str               # "r2r <command> <overrides>" or "python <script> <args>"; leading
                                   # VAR=value words set environment variables; {run_dir} is the
                                   # folder (an r2r command without it gets hydra.run.dir=<folder>);
                                   # {runs} is the root, so {runs}/<experiment>/<name> is another
                                   # manifest's run folder (run that manifest first)
        done: [str, ...]           # files in the folder that mark it finished (default: by command)
        stdout: str                # file in the folder that receives the command's output (optional)
        label: str                 # its row label in tables (default: name)
    tables:                        # what the section shows, in order
      - kind: metrics | across_runs | bounds | seeds | output
        runs: [str, ...]           # run names; "<experiment>:<name>" reads another manifest's run
        title: str                 # caption (optional)
        metrics: [str, ...]        # metrics (rows, columns) or, for seeds, "case:metric"
        controllers: [str, ...]    # controllers shown (default: every one in the folder)
        columns: metrics           # across_runs: metrics, or controllers (one metric, a column each)
        paper: true                # metrics: add the paper's columns (the case's run.json)
        baselines: [str, ...]      # seeds: r2r eval runs whose controllers stand beside the seeds
        file: str                  # output: the file shown (default: the run's stdout file)
        speed: false               # the numbers are times: the CPU they were measured on is named
        note: str                  # a paragraph under the table (optional)

Quote an entry holding ``{seed}`` (``"s{seed}"``): YAML reads a bare ``{...}`` as a mapping.
Run folders live under a root: ``--runs``, else the ``R2R_RUNS`` environment variable, else
``runs/experiments`` (relative to the working directory).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from r2r_toolkit.errors import ConfigError

DEFAULT_ROOT = "runs/experiments"  #: run folders' root when neither --runs nor R2R_RUNS is given
ROOT_ENV = "R2R_RUNS"  #: environment variable naming the root
RECORD = "reproduce.json"  #: written into a folder by a finished command: command, CPU, wall time
TABLE_KINDS = ("metrics", "across_runs", "bounds", "seeds", "output")
#: completion markers of the r2r commands that have one (a run folder holding them all is finished)
DEFAULT_DONE = {"eval": ("metrics.json", "run.json"), "bound": ("bounds.json",), "train": ("summary.json",),
                "tune": ("tune.csv",)}
#: r2r commands that write into hydra.run.dir
HYDRA_COMMANDS = ("eval", "bound", "train", "tune", "export")
#: the kind of run each table kind reads (the r2r command), None: any
TABLE_COMMANDS = {"metrics": "eval", "across_runs": "eval", "bounds": "bound", "seeds": None, "output": None}
PROGRAMS = ("r2r", "python", "python3")
RUN_FIELDS = ("name", "command", "done", "stdout", "label")
TABLE_FIELDS = ("kind", "runs", "title", "metrics", "controllers", "columns", "paper", "baselines", "file",
                "speed", "note")
TOP_FIELDS = ("title", "description", "seeds", "runs", "tables")
NAME = re.compile(r"[a-z0-9][a-z0-9_]*")
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.{}-]*")
ENV_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*=.*")


@dataclass(frozen=True)
class Run:
    """One command and the run folder it writes.

    Attributes
    ----------
    name : str
        The folder's name under ``<root>/<experiment>/``.
    command : str
        The command as the manifest spells it (``{run_dir}`` is the folder).
    done : tuple of str
        Files, relative to the folder, whose presence means the command finished.
    stdout : str or None
        File in the folder that receives the command's standard output.
    label : str
        Its row label in tables.
    """

    name: str
    command: str
    done: tuple[str, ...]
    stdout: Optional[str] = None
    label: str = ""

    @property
    def program(self) -> str:
        """``r2r`` or ``python`` (the first word after any ``VAR=value``)."""
        return command_words(self.command)[1][0]

    @property
    def subcommand(self) -> Optional[str]:
        """The r2r command (``eval``, ``train``, ...), None for a python script."""
        words = command_words(self.command)[1]
        return words[1] if self.program == "r2r" and len(words) > 1 else None


@dataclass(frozen=True)
class TableSpec:
    """One table of a section; the fields are those of the manifest schema (module docstring)."""

    kind: str
    runs: tuple[str, ...]
    title: str = ""
    metrics: tuple[str, ...] = ()
    controllers: tuple[str, ...] = ()
    columns: str = "metrics"
    paper: bool = True
    baselines: tuple[str, ...] = ()
    file: Optional[str] = None
    speed: bool = False
    note: str = ""


@dataclass(frozen=True)
class Experiment:
    """A manifest, its ``{seed}`` entries repeated per seed."""

    name: str
    title: str
    description: str
    runs: tuple[Run, ...]
    tables: tuple[TableSpec, ...]
    seeds: tuple[int, ...] = ()

    def run(self, name: str) -> Run:
        """The run called ``name`` (KeyError if none)."""
        for r in self.runs:
            if r.name == name:
                return r
        raise KeyError(name)


@dataclass(frozen=True)
class RunRef:
    """A run a table reads: the manifest that owns it, the run, and its folder."""

    experiment: str
    run: Run
    folder: Path

    def finished(self) -> bool:
        """Whether every completion marker is in the folder."""
        return not missing_markers(self.run, self.folder)


# --------------------------------------------------------------------------- locations


def experiments_dir() -> Path:
    """``conf/experiment/`` (installed with the configs as ``r2r_conf/experiment``)."""
    from r2r_toolkit.config import config_dir

    return config_dir() / "experiment"


def experiment_names() -> list[str]:
    """The manifests' names, sorted."""
    folder = experiments_dir()
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def runs_root(option: Optional[str] = None) -> Path:
    """The run folders' root: ``option``, else ``$R2R_RUNS``, else :data:`DEFAULT_ROOT`."""
    return Path(option or os.environ.get(ROOT_ENV) or DEFAULT_ROOT)


def run_folder(root: Path, experiment: str, run: Run) -> Path:
    """``<root>/<experiment>/<run name>``."""
    return Path(root) / experiment / run.name


def missing_markers(run: Run, folder: Path) -> list[str]:
    """The completion markers of ``run`` not (yet) in ``folder``."""
    return [f for f in run.done if not (Path(folder) / f).is_file()]


# --------------------------------------------------------------------------- commands


def command_words(command: str) -> tuple[dict[str, str], list[str]]:
    """``({VAR: value}, [program, args...])`` of a manifest command (shell quoting, no shell).

    Raises
    ------
    ValueError
        On unbalanced quotes or a command with no program.
    """
    words = shlex.split(command)
    env = {}
    while words and ENV_WORD.fullmatch(words[0]):
        key, value = words.pop(0).split("=", 1)
        env[key] = value
    if not words:
        raise ValueError("no program after the VAR=value words")
    return env, words


def _appends_run_dir(run: Run) -> bool:
    return run.program == "r2r" and "{run_dir}" not in run.command


def _runs_root(folder: Path) -> str:
    """``{runs}``: the root of every manifest's folders (``folder`` is ``<root>/<experiment>/<name>``)."""
    return str(Path(folder).parent.parent)


def display_command(run: Run, folder: Path) -> str:
    """The command as a shell line: ``{run_dir}`` and ``{runs}`` filled in, hydra.run.dir or ``> file`` added."""
    quoted = shlex.quote(str(folder))
    text = run.command.replace("{run_dir}", quoted).replace("{runs}", shlex.quote(_runs_root(folder)))
    if _appends_run_dir(run):
        text += f" hydra.run.dir={quoted}"
    if run.stdout:
        text += f" > {shlex.quote(str(Path(folder) / run.stdout))}"
    return text


def command_argv(run: Run, folder: Path) -> tuple[dict[str, str], list[str]]:
    """Environment additions and argv of ``run`` (``r2r`` and ``python`` are this interpreter)."""
    env, words = command_words(run.command)
    words = [w.replace("{run_dir}", str(folder)).replace("{runs}", _runs_root(folder)) for w in words]
    head = [sys.executable, "-m", "r2r_cli.main"] if words[0] == "r2r" else [sys.executable]
    argv = head + words[1:]
    if _appends_run_dir(run):
        argv.append(f"hydra.run.dir={folder}")
    return env, argv


# --------------------------------------------------------------------------- loading and validation


def _fail(where: str, message: str) -> ConfigError:
    return ConfigError(f"{where}: {message}")


def _str(where: str, value: Any, required: bool = False) -> str:
    if value is None and not required:
        return ""
    if not isinstance(value, str) or (required and not value.strip()):
        raise ConfigError(f"{where}={value!r}: must be a{' non-empty' if required else ''} string")
    return value


def _str_list(where: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str) or not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{where}={value!r}: must be a list of non-empty strings")
    return tuple(value)


def _bool(where: str, value: Any, default: bool) -> bool:
    if value is None:
        return default
    if not isinstance(value, bool):
        raise ConfigError(f"{where}={value!r}: must be true or false")
    return value


def _fields(where: str, node: Any, allowed: Sequence[str]) -> dict:
    if not isinstance(node, dict):
        raise ConfigError(f"{where or 'the manifest'}: must be a mapping of {', '.join(allowed)}")
    unknown = [k for k in node if k not in allowed]
    if unknown:
        raise ConfigError(f"{where + '.' if where else ''}{unknown[0]}: unknown field; allowed: {', '.join(allowed)}")
    return node


def _check_command(where: str, run: Run) -> None:
    try:
        _, words = command_words(run.command)
    except ValueError as err:
        raise _fail(f"{where}.command", f"{run.command!r} does not parse ({err})") from None
    if words[0] not in PROGRAMS:
        raise _fail(f"{where}.command", f"starts with {words[0]!r}; must be one of {', '.join(PROGRAMS)}")
    if any(w.startswith("hydra.run.dir=") for w in words):
        raise _fail(f"{where}.command", "leave hydra.run.dir out: the folder is <root>/<experiment>/<name>")
    sub = run.subcommand
    if words[0] == "r2r" and sub not in HYDRA_COMMANDS and "{run_dir}" not in run.command:
        raise _fail(f"{where}.command", f"`r2r {sub}` takes no hydra.run.dir: put {{run_dir}} where its folder goes")
    if words[0] != "r2r" and not run.stdout and "{run_dir}" not in run.command:
        raise _fail(f"{where}.command", "a script must write into {run_dir} or name a stdout file")
    if not run.done:
        raise _fail(f"{where}.done", f"required: `{' '.join(words[:2])}` has no default completion marker")


def _parse_run(where: str, node: Any) -> Run:
    d = _fields(where, node, RUN_FIELDS)
    name = _str(f"{where}.name", d.get("name"), required=True)
    if not RUN_NAME.fullmatch(name):
        raise _fail(f"{where}.name", f"{name!r}: letters, digits, _ . - and {{seed}} only (one folder name)")
    command = _str(f"{where}.command", d.get("command"), required=True)
    stdout = _str(f"{where}.stdout", d.get("stdout")) or None
    done = _str_list(f"{where}.done", d.get("done"))
    run = Run(name, command, done, stdout, _str(f"{where}.label", d.get("label")) or name)
    try:
        sub = run.subcommand
    except ValueError:
        sub = None
    if not done:
        run = replace(run, done=DEFAULT_DONE.get(sub or "", ()) or ((stdout,) if stdout else ()))
    _check_command(where, run)
    return run


def _parse_table(where: str, node: Any) -> TableSpec:
    d = _fields(where, node, TABLE_FIELDS)
    kind = d.get("kind")
    if kind not in TABLE_KINDS:
        raise _fail(f"{where}.kind", f"{kind!r} is not a table kind; valid: {', '.join(TABLE_KINDS)}")
    runs = _str_list(f"{where}.runs", d.get("runs"))
    if not runs:
        raise _fail(f"{where}.runs", "required: the runs the table reads")
    if kind in ("metrics", "output") and len(runs) != 1:
        raise _fail(f"{where}.runs", f"a {kind} table reads one run, got {len(runs)}")
    columns = d.get("columns", "metrics")
    if columns not in ("metrics", "controllers"):
        raise _fail(f"{where}.columns", f"{columns!r}: must be metrics or controllers")
    spec = TableSpec(kind, runs, _str(f"{where}.title", d.get("title")), _str_list(f"{where}.metrics", d.get("metrics")),
                     _str_list(f"{where}.controllers", d.get("controllers")), columns,
                     _bool(f"{where}.paper", d.get("paper"), True), _str_list(f"{where}.baselines", d.get("baselines")),
                     _str(f"{where}.file", d.get("file")) or None, _bool(f"{where}.speed", d.get("speed"), False),
                     _str(f"{where}.note", d.get("note")))
    if columns == "controllers" and (kind != "across_runs" or len(spec.metrics) != 1):
        raise _fail(f"{where}.columns", "controllers: an across_runs table of exactly one metric")
    if kind == "seeds" and any(m.count(":") != 1 for m in spec.metrics):
        raise _fail(f"{where}.metrics", "a seeds table's metrics are case:metric (e.g. nominal:tension_mae)")
    return spec


def _seeds(where: str, value: Any) -> tuple[int, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in value):
        raise ConfigError(f"{where}={value!r}: must be a list of integers")
    if len(set(value)) != len(value):
        raise ConfigError(f"{where}={value!r}: each seed at most once")
    return tuple(value)


def _expand(where: str, text: str, seeds: Sequence[int]) -> list[str]:
    if "{seed}" not in text:
        return [text]
    if not seeds:
        raise _fail(where, f"{text!r} holds {{seed}}: list the seeds (seeds: [...])")
    return [text.replace("{seed}", str(s)) for s in seeds]


def _expand_run(where: str, run: Run, seeds: Sequence[int]) -> list[Run]:
    if "{seed}" not in run.name:
        if "{seed}" in run.command:
            raise _fail(f"{where}.name", f"{run.name!r}: a command with {{seed}} needs {{seed}} in its name too")
        return [run]
    _expand(f"{where}.name", run.name, seeds)

    def sub(text: str, seed: int) -> str:
        return text.replace("{seed}", str(seed))

    return [Run(sub(run.name, s), sub(run.command, s), tuple(sub(f, s) for f in run.done), run.stdout,
                sub(run.label, s)) for s in seeds]


def parse_experiment(name: str, node: Any) -> Experiment:
    """An :class:`Experiment` from a manifest's content (a plain mapping), checked.

    Parameters
    ----------
    name : str
        The manifest's name (its file stem).
    node : mapping
        The YAML content.

    Raises
    ------
    ConfigError
        One line ``conf/experiment/<name>.yaml: <field>: <what is wrong>``.
    """
    src = f"conf/experiment/{name}.yaml"
    try:
        d = _fields("", node, TOP_FIELDS)
        seeds = _seeds("seeds", d.get("seeds"))
        if not isinstance(d.get("runs"), list) or not d["runs"]:
            raise ConfigError("runs: required: a list of {name, command}")
        runs = [r for i, n in enumerate(d["runs"]) for r in _expand_run(f"runs[{i}]", _parse_run(f"runs[{i}]", n), seeds)]
        names = [r.name for r in runs]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise ConfigError(f"runs: {dup!r} named twice (one folder per run)")
        if not isinstance(d.get("tables"), list) or not d["tables"]:
            raise ConfigError("tables: required: a list of table specs")
        tables = []
        for i, t in enumerate(d["tables"]):
            spec = _parse_table(f"tables[{i}]", t)
            spec = replace(spec, runs=tuple(x for r in spec.runs for x in _expand(f"tables[{i}].runs", r, seeds)),
                           baselines=tuple(x for r in spec.baselines for x in _expand(f"tables[{i}].baselines", r, seeds)))
            _check_local_refs(f"tables[{i}]", spec, runs)
            tables.append(spec)
        return Experiment(name, _str("title", d.get("title"), required=True), _str("description", d.get("description")),
                          tuple(runs), tuple(tables), seeds)
    except ConfigError as err:
        raise ConfigError(str(err) if str(err).startswith(src) else f"{src}: {err}") from None


def _check_local_refs(where: str, spec: TableSpec, runs: Sequence[Run]) -> None:
    by_name = {r.name: r for r in runs}
    for key, names in (("runs", spec.runs), ("baselines", spec.baselines)):
        for ref in names:
            if ":" in ref:
                continue
            if ref not in by_name:
                raise _fail(f"{where}.{key}", f"{ref!r} is not a run of this manifest; runs: {', '.join(by_name)}")
            _check_kind(where, spec, by_name[ref], key)


def _check_kind(where: str, spec: TableSpec, run: Run, key: str) -> None:
    """``run`` is of the command the table's ``key`` (runs or baselines) reads; ``where``: the table."""
    want = "eval" if key == "baselines" else TABLE_COMMANDS[spec.kind]
    if want is not None and run.subcommand != want:
        raise _fail(f"{where}.{key}", f"{run.name!r} is not an `r2r {want}` run (a {spec.kind} table reads those)")
    if spec.kind == "output" and key == "runs" and not (spec.file or run.stdout):
        raise _fail(f"{where}.file", f"required: run {run.name!r} names no stdout file")


def load_experiment(name: str, check_refs: bool = True) -> Experiment:
    """Read and check ``conf/experiment/<name>.yaml``.

    Parameters
    ----------
    name : str
        A manifest name (:func:`experiment_names`).
    check_refs : bool
        Also check that ``<experiment>:<run>`` references name existing runs of the right kind.

    Raises
    ------
    ConfigError
        An unknown name (the valid ones listed), YAML that does not parse, or a bad field.
    """
    import yaml

    path = experiments_dir() / f"{name}.yaml"
    if not NAME.fullmatch(str(name)) or not path.is_file():
        raise ConfigError(f"experiment {name!r}: no conf/experiment/{name}.yaml; valid: "
                          f"{', '.join(experiment_names()) or '(none)'}, all")
    try:
        node = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"conf/experiment/{name}.yaml: not valid YAML ({str(err).splitlines()[0]})") from None
    exp = parse_experiment(name, node)
    if check_refs:
        for i, spec in enumerate(exp.tables):
            for key, names in (("runs", spec.runs), ("baselines", spec.baselines)):
                for ref in (r for r in names if ":" in r):
                    where = f"conf/experiment/{name}.yaml: tables[{i}]"
                    _, run = _resolve_foreign(f"{where}.{key}", ref)
                    _check_kind(where, spec, run, key)
    return exp


def _resolve_foreign(where: str, ref: str) -> tuple[Experiment, Run]:
    exp_name, run_name = ref.split(":", 1)
    try:
        other = load_experiment(exp_name, check_refs=False)
    except ConfigError as err:
        raise ConfigError(f"{where}: {ref!r}: {err}") from None
    try:
        return other, other.run(run_name)
    except KeyError:
        raise ConfigError(f"{where}: {ref!r}: experiment {exp_name} has no run {run_name!r}; runs: "
                          f"{', '.join(r.name for r in other.runs)}") from None


def resolve(exp: Experiment, ref: str, root: Path) -> RunRef:
    """The run a table entry names (``<name>``, or ``<experiment>:<name>``) and its folder."""
    if ":" in ref:
        other, run = _resolve_foreign(f"conf/experiment/{exp.name}.yaml", ref)
        return RunRef(other.name, run, run_folder(root, other.name, run))
    run = exp.run(ref)
    return RunRef(exp.name, run, run_folder(root, exp.name, run))


def load_all() -> list[Experiment]:
    """Every manifest, checked."""
    return [load_experiment(n) for n in experiment_names()]


# --------------------------------------------------------------------------- running what is missing


@dataclass
class Step:
    """One command of an experiment: its run, its folder, and whether it is finished."""

    experiment: str
    run: Run
    folder: Path
    finished: bool = False
    display: str = field(default="")


def plan(exp: Experiment, root: Path) -> list[Step]:
    """The commands of ``exp`` in order, each marked finished where its folder has every marker."""
    steps = []
    for run in exp.runs:
        folder = run_folder(root, exp.name, run)
        steps.append(Step(exp.name, run, folder, not missing_markers(run, folder), display_command(run, folder)))
    return steps


#: runs one step: (env additions, argv, folder, stdout file or None) -> exit code
Runner = Callable[[dict, list, Path, Optional[Path]], int]


def subprocess_runner(env: dict, argv: list, folder: Path, stdout: Optional[Path]) -> int:
    """Run ``argv`` (the working directory unchanged); its output goes to the terminal and, where
    ``stdout`` is given, into that file (written to a temporary name, moved there on success)."""
    import subprocess

    full_env = {**os.environ, **env}
    if stdout is None:
        return subprocess.run(argv, env=full_env, check=False).returncode
    Path(folder).mkdir(parents=True, exist_ok=True)
    tmp = stdout.with_name(f".{stdout.name}.tmp")
    with open(tmp, "w") as fh, subprocess.Popen(argv, env=full_env, stdout=subprocess.PIPE, text=True) as proc:
        for line in proc.stdout:
            sys.stdout.write(line)
            fh.write(line)
    if proc.returncode == 0:
        tmp.replace(stdout)
    return proc.returncode


def write_record(step: Step, wall_s: float, load: Optional[float]) -> None:
    """Write :data:`RECORD` into the step's folder: its command, the CPU, the load and wall time [s]."""
    from datetime import datetime, timezone

    from r2r_toolkit.cpu import cpu_description

    rec = {"command": step.display, "cpu": cpu_description(), "load_average_1min_at_start": load,
           "wall_time_s": round(wall_s, 3), "finished": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    tmp = step.folder / f".{RECORD}.tmp"
    tmp.write_text(json.dumps(rec, indent=1) + "\n")
    tmp.replace(step.folder / RECORD)


def read_record(folder: Path) -> Optional[dict]:
    """The :data:`RECORD` of a folder, None where there is none (not made by ``r2r reproduce``)."""
    try:
        return json.loads((Path(folder) / RECORD).read_text())
    except (OSError, ValueError):
        return None


def run_step(step: Step, runner: Runner = subprocess_runner) -> Optional[str]:
    """Run one step; return None, or why it failed (one line)."""
    env, argv = command_argv(step.run, step.folder)
    if step.run.program != "r2r":  # an r2r command's Hydra makes its folder; a script's is made here
        step.folder.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    t0 = time.perf_counter()
    out = step.folder / step.run.stdout if step.run.stdout else None
    code = runner(env, argv, step.folder, out)
    if code != 0:
        return f"{step.experiment}/{step.run.name}: exit code {code}"
    missing = missing_markers(step.run, step.folder)
    if missing:
        return f"{step.experiment}/{step.run.name}: finished without writing {', '.join(missing)}"
    write_record(step, time.perf_counter() - t0, load)
    return None


def reproduce(exp: Experiment, root: Path, runner: Runner = subprocess_runner,
              echo: Callable[[str], None] = print, jobs: int = 1) -> list[str]:
    """Run the unfinished commands of ``exp`` (each printed first); return the failures.

    A failed command is reported and the others run (the runs of a manifest are independent).
    ``jobs`` > 1 runs that many commands at once (each its own process; give each one torch
    thread, ``OMP_NUM_THREADS=1``, and no more jobs than cores), in manifest order.
    """
    from concurrent.futures import ThreadPoolExecutor

    if int(jobs) < 1:
        raise ConfigError(f"reproduce: jobs={jobs}: must be an integer >= 1")
    steps = plan(exp, root)
    todo = []
    for i, step in enumerate(steps, 1):
        tag = f"[reproduce] {exp.name} {i}/{len(steps)} {step.run.name}"
        if step.finished:
            echo(f"{tag}: finished ({', '.join(step.run.done)} present), skipped")
        else:
            todo.append((tag, step))

    def one(item: tuple[str, Step]) -> Optional[str]:
        tag, step = item
        echo(f"{tag}: $ {step.display}")
        err = run_step(step, runner)
        echo(f"{tag}: failed: {err}" if err else f"{tag}: done")
        return err

    with ThreadPoolExecutor(max_workers=int(jobs)) as pool:
        return [err for err in pool.map(one, todo) if err]
