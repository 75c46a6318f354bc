"""One writer per folder: a live holder refuses a second writer by pid; a dead one's lock is taken."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from r2r_toolkit.runlock import LOCK_NAME, RunLockError, run_lock

HOLD = ("import sys, time\n"
        "from r2r_toolkit.runlock import run_lock\n"
        "with run_lock(sys.argv[1], 'train'):\n"
        "    print('held', flush=True)\n"
        "    time.sleep(120)\n")


@pytest.fixture
def holder(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "run")], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    yield proc
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_live_holder_is_named_and_a_dead_ones_lock_taken_over(tmp_path, holder):
    with pytest.raises(RunLockError, match=f"r2r train \\(pid {holder.pid}\\)"):
        with run_lock(tmp_path / "run", "eval"):
            pass
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    with run_lock(tmp_path / "run", "eval") as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()


def test_stale_lock_file_of_a_gone_pid_is_taken(tmp_path):
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 2 ** 22 + 12345, "command": "train"}))
    with run_lock(tmp_path, "report"):
        with run_lock(tmp_path, "report"):  # re-entrant within the process
            pass
    with run_lock(tmp_path, "train"):
        pass


def test_second_cli_writer_is_one_error_line(tmp_path, holder):
    t0 = time.time()
    res = subprocess.run([sys.executable, "-m", "r2r_cli.main", "eval", "controller=feedforward", "case.n_episodes=1",
                          "figures=false", f"hydra.run.dir={tmp_path / 'run'}"],
                         capture_output=True, text=True, timeout=120, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and f"pid {holder.pid}" in lines[0], res.stderr
    assert not (tmp_path / "run" / "metrics.json").exists() and time.time() - t0 < 120
