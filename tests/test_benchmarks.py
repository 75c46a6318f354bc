"""Every benchmark script runs (tiny budgets) and prints its in-run peer ratio; no timing is asserted."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_benchmarks_run_quick(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run_all.py"), "--quick", "--out", str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT, timeout=900,
                         env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    names = {p.stem for p in tmp_path.glob("*.txt")}
    assert names == {"env_step", "batched_env", "mpc_solve", "inference_latency", "train_throughput", "fast_sac",
                     "fast_sac_duel", "fast_sac_engines", "marl_throughput"}
    assert "x peer" in (tmp_path / "env_step.txt").read_text()
    assert "x SB3 run" in (tmp_path / "fast_sac_duel.txt").read_text()
    assert "x the hand-written engine" in (tmp_path / "fast_sac_engines.txt").read_text()
    assert "x PettingZoo" in (tmp_path / "marl_throughput.txt").read_text()
