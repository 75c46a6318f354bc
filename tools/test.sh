#!/usr/bin/env bash
# Install the toolkit with its test extras into .venv, check style and import layers, and run the
# whole test suite (a plain `pytest` leaves out the tests marked slow).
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
lint-imports                                       # the one-way layers of pyproject.toml
python -m pytest -q -m "slow or not slow" "$@"      # the whole suite: the default run and the slow tests
