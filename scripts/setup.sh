#!/usr/bin/env bash
# Install robo into ./.venv with a CPU build of PyTorch.
#   bash scripts/setup.sh        runtime only
#   bash scripts/setup.sh dev    plus the test tools
# TORCH_SPEC overrides the torch requirement (default torch==2.13.0, whose CPU wheel this
# machine's pip finds locally; elsewhere point pip at PyTorch's CPU wheel index or pick your CUDA build).
set -euo pipefail
cd "$(dirname "$0")/.."
extra=${1:+[$1]}
# MuJoCo renders offscreen through EGL (Mesa's software rasteriser when there is no GPU).
if ! ldconfig -p 2>/dev/null | grep -q "libEGL_mesa.so.0"; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
  else
    echo "setup: install Mesa's EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri) for offscreen rendering" >&2
  fi
fi
python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check "${TORCH_SPEC:-torch==2.13.0}"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".${extra}"
echo "setup: robo installed in .venv (activate with: . .venv/bin/activate)"
