#!/usr/bin/env bash
# Installs what is needed (from the lock), then runs the checks CI runs: ruff (lint, format),
# mypy on the core, and the test suite without the tests marked slow.
#
#   bash tools/test.sh            the default suite (what .ci/run runs)
#   bash tools/test.sh --slow     every test, slow ones included, with the Ray and SLURM
#                                 launchers installed from requirements/lock-slow.txt
#   bash tools/test.sh --latest   the default suite in .venv-latest, built from the newest
#                                 releases of the day (catches a breaking release early)
#
# Further arguments go to pytest (e.g. bash tools/test.sh -k regression).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=""
case "${1:-}" in
  --slow | --latest) mode=$1; shift ;;
esac
bash tools/bootstrap.sh $mode
export MUJOCO_GL=${MUJOCO_GL:-egl}
venv=.venv
marker=(-m "not slow")
case "$mode" in
  --slow)
    marker=()
    # The launcher tests fail, not skip, when their packages are missing.
    export TASKGRASP_REQUIRE_EXTRAS=1
    ;;
  --latest) venv=.venv-latest ;;
esac
if [ "$mode" != --latest ]; then
  # Lint and types are checked against the locked ruff and mypy; a newer linter's new
  # rules are not a broken release.
  "$venv/bin/ruff" check .
  "$venv/bin/ruff" format --check .
  "$venv/bin/mypy"
fi
"$venv/bin/python" -m pytest -q -p no:cacheprovider "${marker[@]}" "$@"
