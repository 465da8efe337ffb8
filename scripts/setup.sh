#!/usr/bin/env bash
# Installs everything ipr-exp needs on a fresh Debian/Ubuntu machine: Mesa for CPU
# rendering (MuJoCo through EGL), a Python 3.11 virtual environment in .venv, torch,
# and the package with its dev extra. Safe to rerun: finished steps are skipped.
set -euo pipefail
cd "$(dirname "$0")/.."

need_pkgs=()
for pkg in libegl1 libegl-mesa0 libgl1 libgles2 git make; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_pkgs+=("$pkg")
done
if [ ${#need_pkgs[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_pkgs[@]}"
fi

PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv

stamp=.venv/.ipr-exp-installed
want=$(sha256sum pyproject.toml | cut -c1-16)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  # torch first, pinned, so nothing pulls another build in
  .venv/bin/python -m pip install -q torch==2.14.1 torchvision==0.29.1
  .venv/bin/python -m pip install -q -e ".[dev]"
  echo "$want" > "$stamp"
fi
# DVC's default remote, a local folder, so dvc push / pull work offline.
mkdir -p dvcstore
