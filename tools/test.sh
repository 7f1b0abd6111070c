#!/usr/bin/env bash
# Installs what is needed, then runs the checks CI runs: ruff (lint, format), mypy on the core,
# and the test suite without the tests marked slow (pass "--slow" to include them).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/bootstrap.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
marker=(-m "not slow")
if [ "${1:-}" = "--slow" ]; then marker=(); shift; fi
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/mypy
.venv/bin/python -m pytest -q -p no:cacheprovider "${marker[@]}" "$@"
