#!/usr/bin/env bash
# The whole test suite: lint, types (strict on core/), tests.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${LEAD_HIL_VENV:-.venv}/bin/python
"$PY" -m ruff check .
"$PY" -m mypy core hil firmware_emulators pybullet_world
"$PY" -m pytest -q -p no:cacheprovider "$@"
