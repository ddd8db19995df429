#!/usr/bin/env bash
# The whole test suite: lint, types (strict on core/), tests. What CI runs.
#   bash ci/test.sh [PYTEST ARGS...]          everything
#   bash ci/test.sh --fast [PYTEST ARGS...]   the fast tier for development: without the tests marked
#                                             slow (the runs of the core, real-time runs; pyproject.toml)
# Tests marked pace (elapsed wall time) are skipped where CI is set (tests/conftest.py). pytest-xdist runs
# them on every core (-n auto): each rig run has its own ports, hub, sockets and recording.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${LEAD_HIL_VENV:-.venv}/bin/python
tier=()
if [[ ${1:-} == --fast ]]; then
    shift
    tier=(-m "not slow")
fi
"$PY" -m ruff check .
"$PY" -m mypy core hil firmware_emulators pybullet_world
"$PY" -m pytest -q -p no:cacheprovider -n auto "${tier[@]}" "$@"
