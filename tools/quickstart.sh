#!/usr/bin/env bash
# Install the toolkit into .venv and run the main job at the quick budget: the baselines and the
# zoo's learned controller (zoo:three_phase_s43, residual_sac) on both test cases, a small
# curriculum x seed SAC ablation (a pipeline check: minutes of training, not a result), and the
# reproduction report built from them. The same pipeline at the paper's budget is `r2r ablate`.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q "torch==2.13.0" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
python -m pip install -q -e ".[dev]"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
r2r plant
r2r zoo
r2r eval case=nominal "controllers=[zoo,lqr,mpc,pi,feedforward]" hydra.run.dir=runs/quickstart/eval_nominal
r2r eval case=step "controllers=[zoo,lqr,mpc,pi,feedforward]" hydra.run.dir=runs/quickstart/eval_step
r2r ablate preset=quick seed=42 ablate_dir=runs/quickstart/ablate
r2r report "runs=[runs/quickstart]" out=runs/quickstart/report "baselines=[zoo,lqr,mpc,pi]"
echo "report: runs/quickstart/report/index.md"
