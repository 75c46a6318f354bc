#!/usr/bin/env bash
# Install the toolkit into .venv and run the main job on a sensible default: train one seed of the
# default learner (apg, analytic policy gradients; model-based) from scratch at half its budget
# (50 iterations), score its best and last models beside the zoo's policy and the baselines on both
# test cases, and build the reproduction report from them. The full budget is `r2r train seed=S`
# (100 iterations); the paper's recipe is `r2r train algo=sac`, the model-free learner that learns
# this line `r2r train algo=residual_sac`.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q "torch==2.13.0" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
python -m pip install -q -e ".[dev]"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
r2r plant
r2r zoo
r2r train seed=1 algo.total_timesteps=1600000 progress_bar=false hydra.run.dir=runs/quickstart/train
for case in nominal step; do
  r2r eval case=$case "controllers=[sac,zoo,lqr,mpc,pi,feedforward]" checkpoint=runs/quickstart/train \
      hydra.run.dir=runs/quickstart/eval_$case
done
r2r report "runs=[runs/quickstart]" out=runs/quickstart/report "baselines=[zoo,lqr,mpc,pi]"
echo "report: runs/quickstart/report/index.md"
