"""Add a trained run (fast SAC or apg) to the policy zoo (r2r_toolkit/zoo/policies/).

    python tools/zoo_add.py --run <lockstep dir>/three_phase_s43 --name three_phase_s43 --which best \
        --command "r2r train algo=residual_sac seed=43 ..." --description "..."

Scores the actor on both test cases beside feed-forward and LQR and writes the card.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from r2r_toolkit.training.zoo_entry import add_entry


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", required=True, type=Path, help="a fast SAC or apg run folder (best_actor.npz, summary.json)")
    p.add_argument("--name", required=True, help="zoo name (checkpoint=zoo:<name>)")
    p.add_argument("--which", default="best", choices=("best", "last"))
    p.add_argument("--command", required=True, help="the command that trained it (recorded in the card)")
    p.add_argument("--description", default="")
    p.add_argument("--commit", default=None, help="the commit the run was trained on (default: this checkout's)")
    a = p.parse_args()
    card = add_entry(a.run, a.name, a.which, a.command, a.description, commit=a.commit)
    print(json.dumps({k: card[k] for k in ("name", "learner", "seed", "steps", "model", "scores")}, indent=1))


if __name__ == "__main__":
    main()
