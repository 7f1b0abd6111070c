#!/usr/bin/env bash
# Installs what taskgrasp needs on a fresh Debian machine with Python 3.11, idempotently:
# system libraries (libusb for Open3D; EGL/OSMesa for headless MuJoCo rendering), then a
# virtual environment with every Python package at the exact version and hash of a
# committed lock (requirements/lock*.txt, made by tools/lock.sh), and the project itself.
#
#   bash tools/bootstrap.sh            .venv from requirements/lock.txt (core + dev tools)
#   bash tools/bootstrap.sh --slow     .venv from requirements/lock-slow.txt (+ Ray, submitit)
#   bash tools/bootstrap.sh --latest   .venv-latest from the newest releases of the day
#
# The environment is rebuilt from scratch whenever its lock changed, so it holds exactly
# what the lock lists. torch is the CPU build (2.13.0+cpu, pinned in requirements/torch.in):
# pip finds it through its configured find-links or an extra index with PyTorch's CPU
# wheels (PIP_EXTRA_INDEX_URL); the CUDA build on PyPI pulls several GB of CUDA libraries.
set -euo pipefail
cd "$(dirname "$0")/.."

mode=locked
case "${1:-}" in
  "") ;;
  --slow) mode=slow ;;
  --latest) mode=latest ;;
  *) echo "bootstrap.sh: unknown option '$1' (expected --slow or --latest)" >&2; exit 2 ;;
esac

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
"$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
  echo "bootstrap.sh: the lock is made for Python 3.11; $PY is $("$PY" -V 2>&1)" >&2
  echo "  (set PYTHON=/path/to/python3.11)" >&2
  exit 2
}

pip_hint() {
  echo "bootstrap.sh: pip could not install $1." >&2
  echo "  torch==2.13.0+cpu is not on PyPI: give pip PyTorch's CPU wheel index" >&2
  echo "  (PIP_EXTRA_INDEX_URL) or a folder holding the wheel (PIP_FIND_LINKS)." >&2
  exit 1
}

if [ "$mode" = latest ]; then
  # The newest release of every dependency that pyproject.toml's ranges allow, today; torch
  # stays the CPU build of requirements/torch.in. Rebuilt on every call.
  venv=.venv-latest
  rm -rf "$venv"
  "$PY" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip setuptools wheel
  "$venv/bin/python" -m pip install -q -r requirements/torch.in || pip_hint "torch"
  "$venv/bin/python" -m pip install -q --upgrade --upgrade-strategy eager \
    -c requirements/torch.in -e ".[dev,ray,slurm]"
  "$venv/bin/python" -m pip freeze --exclude-editable > "$venv/freeze.txt"
  echo "bootstrap.sh: $venv holds the newest releases; versions that differ from the lock:"
  "$venv/bin/python" - requirements/lock-slow.txt "$venv/freeze.txt" <<'EOF'
import re, sys
def pins(path):
    out = {}
    for line in open(path):
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;\\]+)", line)
        if m:
            out[re.sub(r"[-_.]+", "-", m[1]).lower()] = m[2]
    return out
lock, new = pins(sys.argv[1]), pins(sys.argv[2])
diff = [(k, lock.get(k, "-"), v) for k, v in sorted(new.items()) if lock.get(k) != v]
for name, old, now in diff:
    print(f"  {name}: {old} -> {now}")
print(f"  ({len(diff)} of {len(new)} packages)")
EOF
  exit 0
fi

venv=.venv
lock=requirements/lock.txt
[ "$mode" = slow ] && lock=requirements/lock-slow.txt
built_from() { echo "$(sha256sum < "$1" | cut -c1-16) $1"; }
stamp=$venv/.taskgrasp-lock
have=$(cat "$stamp" 2>/dev/null || true)
# The --slow environment is the default one plus the launchers' packages, at the same
# versions (tools/lock.sh compiles it under the default lock): it serves both.
if [ "$have" != "$(built_from "$lock")" ] &&
   { [ "$mode" = slow ] || [ "$have" != "$(built_from requirements/lock-slow.txt)" ]; }; then
  echo "bootstrap.sh: building $venv from $lock (a few minutes)" >&2
  rm -rf "$venv"
  "$PY" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --require-hashes --no-deps -r "$lock" ||
    pip_hint "the packages of $lock"
  built_from "$lock" > "$stamp"
fi
# The project itself (its entry points live in pyproject.toml), again when that changed.
if [ ! -f "$venv/.taskgrasp-project" ] || [ pyproject.toml -nt "$venv/.taskgrasp-project" ]; then
  "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e .
  "$venv/bin/python" -m pip check
  touch "$venv/.taskgrasp-project"
fi
