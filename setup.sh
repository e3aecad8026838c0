#!/usr/bin/env bash
# Create .venv/ in the repo root and install the project into it. Safe to run again.
# torch==2.13.0 goes first: its CPU build is what the pinned range resolves to, and installing it
# before the project keeps pip from pulling a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[test]"
echo "setup: .venv ready ($(.venv/bin/python -c 'import torch, mujoco, gymnasium; print(f"torch {torch.__version__}, mujoco {mujoco.__version__}, gymnasium {gymnasium.__version__}")'))"
