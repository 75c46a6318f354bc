"""One writer per output folder: an advisory lock file that train, eval, tune, ablate and report take.

The lock is ``<folder>/.r2r.lock``, held with ``fcntl.flock`` for as long as the command writes
there; the file records the holder's pid and command. A second writer finds it held and ends
with one line naming that pid (:class:`RunLockError`). The kernel releases a ``flock`` when its
process ends however it ends (``kill -9`` included), so the lock of a process that is gone is
simply taken over; the file itself stays (removing it would race with a new holder). Taking the
lock again in the process that holds it is a no-op (a training run scores itself into its own
folder). POSIX only (``fcntl``).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from pathlib import Path
from typing import Iterator, Union

from r2r_toolkit.errors import ConfigError

LOCK_NAME = ".r2r.lock"
_HELD: dict[Path, int] = {}  # folder -> fd of the locks this process holds


class RunLockError(ConfigError):
    """Another live process holds the folder's lock."""


def _holder(fd: int) -> dict:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return json.loads(os.read(fd, 4096).decode() or "{}")
    except (OSError, ValueError):
        return {}


@contextlib.contextmanager
def run_lock(folder: Union[str, os.PathLike], command: str) -> Iterator[Path]:
    """Hold ``folder``'s lock for the ``with`` block (the folder is created if need be).

    Parameters
    ----------
    folder : path
        The folder the command writes.
    command : str
        What holds it (``train``, ``eval``, ...), written into the lock file for the message.

    Raises
    ------
    RunLockError
        A live process holds the lock: one line naming its pid and command.
    """
    path = Path(folder).resolve()
    if path in _HELD:
        yield path / LOCK_NAME
        return
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        h = _holder(fd)
        os.close(fd)
        raise RunLockError(f"{path}: r2r {h.get('command', '?')} (pid {h.get('pid', '?')}) is writing this folder; "
                           "wait for it to end or write elsewhere (one writer per folder)") from None
    try:
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps({"pid": os.getpid(), "command": command}).encode())
        _HELD[path] = fd
        yield path / LOCK_NAME
    finally:
        _HELD.pop(path, None)
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
