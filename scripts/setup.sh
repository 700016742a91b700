#!/usr/bin/env bash
# Set up wcrl on a fresh machine: a virtual environment in .venv with CPU PyTorch and wcrl
# installed editable with its test extras. Idempotent: re-running only installs what is missing.
#   WCRL_PYTHON=python3.11 bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${WCRL_PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# torch first, pinned: an unpinned requirement would pull a multi-GB CUDA build. 2.13.0 is the
# CPU build this project is tested with (other machines: add --index-url https://download.pytorch.org/whl/cpu).
.venv/bin/python -m pip install -q --disable-pip-version-check "torch==2.13.0"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"
.venv/bin/python -c "import wcrl.envs, torchrl, pybullet; print('wcrl ready: torchrl', torchrl.__version__)"
