#!/usr/bin/env bash
# Regenerates the committed locks from pyproject.toml's ranges with uv's resolver, every
# package at an exact version with the hashes of all its files on the index:
#   requirements/lock.txt       core + dev tools (what tools/bootstrap.sh installs)
#   requirements/lock-slow.txt  the same versions + the Ray and SLURM launchers' packages
# Run it to move the lock forward (after `bash tools/test.sh --latest` passed), then rerun
# the measured figures that the new versions may change (CONTRIBUTING.md).
# uv is pinned and lives in .venv-tools; torch is the CPU build of requirements/torch.in,
# found through pip's configured find-links (or UV_FIND_LINKS / UV_EXTRA_INDEX_URL).
set -euo pipefail
cd "$(dirname "$0")/.."
UV_VERSION=0.13.15
PY=${PYTHON:-python3.11}
if [ "$(.venv-tools/bin/uv --version 2>/dev/null | cut -d' ' -f2)" != "$UV_VERSION" ]; then
  rm -rf .venv-tools
  "$PY" -m venv .venv-tools
  .venv-tools/bin/python -m pip install -q "uv==$UV_VERSION"
fi
links=()
for d in $(pip config get global.find-links 2>/dev/null || true) ${PIP_FIND_LINKS:-}; do
  [ -d "$d" ] && links+=(--find-links "$d")
done
compile() {
  .venv-tools/bin/uv pip compile --quiet --python-version 3.11 \
    --python-platform x86_64-manylinux_2_28 --generate-hashes --no-header --annotation-style line \
    "${links[@]}" pyproject.toml requirements/build.in requirements/torch.in "$@"
}
# The slow lock is resolved first and the default one under its versions, so the two agree
# on every shared package (the Ray launcher holds cloudpickle < 3, hence joblib 1.5).
{
  echo "# Made by tools/lock.sh (uv $UV_VERSION): core + dev + the Ray and SLURM launchers"
  echo "# (extras ray, slurm), requirements/lock.txt's versions and more. Do not edit."
  compile --extra dev --extra ray --extra slurm
} > requirements/lock-slow.txt.new
cp requirements/lock-slow.txt.new requirements/lock-slow.txt
{
  echo "# Made by tools/lock.sh (uv $UV_VERSION) from pyproject.toml, requirements/build.in and"
  echo "# requirements/torch.in: core + dev. Do not edit: rerun tools/lock.sh."
  compile --extra dev --constraint requirements/lock-slow.txt
} > requirements/lock.txt.new
mv requirements/lock.txt.new requirements/lock.txt
mv requirements/lock-slow.txt.new requirements/lock-slow.txt
echo "lock.sh: $(grep -cE '^[A-Za-z0-9_.-]+==' requirements/lock.txt) packages in requirements/lock.txt," \
  "$(grep -cE '^[A-Za-z0-9_.-]+==' requirements/lock-slow.txt) in requirements/lock-slow.txt"
