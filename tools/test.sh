#!/usr/bin/env bash
# Install the toolkit with its test extras into .venv and run the whole test suite.
# The CPU build of torch goes in first, so the torch requirement does not pull a CUDA build;
# set TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu on a machine without a local wheel.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
python -m pip install -q "torch==2.13.0" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
python -m pip install -q -e ".[dev]"
python -m ruff check .
python -m pytest -q "$@"
