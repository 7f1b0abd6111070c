#!/usr/bin/env bash
# Installs what is needed, then runs one trial (default: screwdriver, handover, Panda, MuJoCo).
# Extra arguments are Hydra overrides, e.g.: bash tools/trial.sh +sim=pybullet task=tool_use
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/bootstrap.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
exec .venv/bin/taskgrasp "$@"
