"""``python -m r2r_toolkit.training.ppo [overrides]``: ``r2r train algo=ppo`` without the CLI."""

from __future__ import annotations

import json
import sys
import time
from typing import Optional


def main(argv: Optional[list] = None) -> int:
    """Compose ``conf/train.yaml`` with ``algo=ppo`` and the overrides (``run_dir=<folder>`` picks
    the run folder; default ``runs/ppo/<view>_s<seed>_<time>``), check it and train."""
    from r2r_toolkit.config import ConfigError, compose
    from r2r_toolkit.training.ppo.training import train_ppo
    from r2r_toolkit.training.ppo.validation import validate_ppo

    args = list(sys.argv[1:] if argv is None else argv)
    run_dir = next((a.split("=", 1)[1] for a in args if a.startswith("run_dir=")), None)
    args = [a for a in args if not a.startswith("run_dir=")]
    try:
        cfg = compose("train", ["algo=ppo", *args])
        validate_ppo(cfg)
        run_dir = run_dir or f"runs/ppo/{cfg.algo.view}_s{cfg.seed}_{time.strftime('%Y%m%d_%H%M%S')}"
        summary = train_ppo(cfg, run_dir)
    except ConfigError as err:  # PPOConfigError is one
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({k: v for k, v in summary.items() if k != "config"}, indent=2))
    print(f"run folder: {run_dir}")
    return 0
