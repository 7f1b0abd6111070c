#!/usr/bin/env bash
# Installs what taskgrasp needs on a fresh Debian machine with Python 3.11, idempotently:
# system libraries (libusb for Open3D; EGL/OSMesa for headless MuJoCo rendering), a virtual
# environment in .venv, torch==2.13.0 (pinned: an unpinned torch pulls a multi-GB CUDA build),
# and the project with its development tools.
set -euo pipefail
cd "$(dirname "$0")/.."

PKGS=(libusb-1.0-0 libegl1 libgl1 libgles2 libgl1-mesa-dri libosmesa6)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv
stamp=.venv/.taskgrasp-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q torch==2.13.0
  .venv/bin/python -m pip install -q -e ".[dev]"
  touch "$stamp"
fi
