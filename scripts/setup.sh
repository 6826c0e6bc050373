#!/usr/bin/env bash
# Install robo into ./.venv from the lock: requirements/*.txt, every package pinned with its hashes
# (written by `python3 scripts/lock.py`), so every machine gets the same environment.
#   bash scripts/setup.sh        the main job's set (requirements/runtime.txt: robo and policy=vla's encoder)
#   bash scripts/setup.sh dev    the tests' set (requirements/dev.txt: plus the test tools and the slurm
#                                and hdf5 extras), openpi's client, tokenizers 1.x beside it, chromium
#   bash scripts/setup.sh aloha | metaworld
#                                an outside benchmark's own environment, .venv-<extra>, layered over .venv
#                                (run after the line above): its own MuJoCo (3.8.1 | 3.3.0) and packages
#                                (requirements/<extra>.txt) shadow .venv's, everything else is .venv's
# ROBO_VENV    the environment's folder instead of .venv (CI installs the main job's set into a fresh one)
# TORCH_SPEC   another PyTorch build instead of the locked CPU wheel, e.g. a CUDA one:
#              TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128"
#              (installed with its own dependencies, without hash checking; the rest stays locked)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${ROBO_VENV:-.venv}
req=requirements
# --no-deps: the lock is the whole environment; hashes: every file is the one the lock was made with
# Byte-compile at install only where Python will not do it itself on first import
# (PYTHONDONTWRITEBYTECODE set): then every process would recompile torch's modules. Otherwise
# Python writes each module's .pyc when it is first imported, which compiles only what runs.
compile=--no-compile
[ -n "${PYTHONDONTWRITEBYTECODE:-}" ] && compile=--compile
locked() {
  local log; log=$(mktemp)
  if ! "$1/bin/python" -m pip install -q --disable-pip-version-check "$compile" --no-deps --require-hashes "${@:2}" \
      >"$log" 2>&1; then
    cat "$log" >&2; rm -f "$log"; echo "setup: installing ${*:2} into $1 failed" >&2; return 1
  fi
  grep -v -E "^WARNING: Location .* is ignored" "$log" || true; rm -f "$log"
}
# An environment built from these lock files (and this setup.sh, pyproject.toml and Python) records their hash;
# running the same line again finds it up to date and leaves it as it is.
stamp() { cat "$@" scripts/setup.sh pyproject.toml 2>/dev/null | sha256sum | cut -c1-16; python3 --version
  echo "${TORCH_SPEC:-}$compile"; }
current() { [ -f "$1/.robo-setup" ] && [ "$(cat "$1/.robo-setup")" = "$(stamp "${@:2}")" ] && "$1/bin/python" -c "import robo" 2>/dev/null; }
if [ "${1:-}" = aloha ] || [ "${1:-}" = metaworld ]; then
  # gym-aloha needs MuJoCo < 3.9 and metaworld pins 3.3.0, while robo's own tasks run on the newest.
  # A venv whose own site-packages come first, then .venv's (a .pth line adds them at the end):
  # it installs only what requirements/$1.txt changes, and robo's core keeps its MuJoCo in .venv.
  [ -x "$venv/bin/python" ] || { echo "setup: run 'bash scripts/setup.sh dev' first ($venv is the base of $venv-$1)" >&2; exit 1; }
  overlay="$venv-$1"
  if current "$overlay" "$req/$1.txt" "$req/dev.txt"; then echo "setup: $overlay is up to date"; exit 0; fi
  rm -rf "$overlay" && python3 -m venv "$overlay"
  base=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
  own=$("$overlay/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
  # the base's packages as links in one folder, MuJoCo left out: its package is a pkgutil namespace,
  # so a second copy anywhere on sys.path would mix modules of two versions
  mkdir -p "$overlay/base"
  for entry in "$base"/*; do
    case "$(basename "$entry")" in mujoco*) ;; *) ln -s "$(realpath "$entry")" "$overlay/base/" ;; esac
  done
  echo "import site; site.addsitedir('$(realpath "$overlay/base")')" > "$own/zz_robo_base.pth"
  locked "$overlay" -r "$req/$1.txt"
  # .venv's console scripts run .venv's python: the overlay gets its own dvc, pytest and robo
  for tool in dvc pytest; do
    printf '#!/bin/sh\nexec "$(dirname "$0")/python" -m %s "$@"\n' "$tool" > "$overlay/bin/$tool"
    chmod +x "$overlay/bin/$tool"
  done
  printf '#!/bin/sh\nexec "$(dirname "$0")/python" -m robo.cli "$@"\n' > "$overlay/bin/robo"
  chmod +x "$overlay/bin/robo"
  "$overlay/bin/python" -c "import mujoco, robo; print('setup: $overlay has MuJoCo', mujoco.__version__)"
  stamp "$req/$1.txt" "$req/dev.txt" > "$overlay/.robo-setup"
  exit 0
fi
case "${1:-}" in
  "") lock=runtime ;;
  dev) lock=dev ;;
  *) echo "setup: unknown set '$1' (none, dev, aloha or metaworld)" >&2; exit 2 ;;
esac
# MuJoCo renders offscreen through EGL (Mesa's software rasteriser when there is no GPU).
apt_install() {
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    # one apt-get at a time when several setups run side by side (CI builds its environments so)
    flock /tmp/robo-setup-apt.lock sh -c "apt-get update -qq && apt-get install -y -qq $* >/dev/null"
  else
    echo "setup: install $* (Debian package names) for $purpose" >&2
  fi
}
if ! ldconfig -p 2>/dev/null | grep -q "libEGL_mesa.so.0"; then
  purpose="MuJoCo's offscreen rendering" apt_install libegl1 libegl-mesa0 libgl1-mesa-dri
fi
files=("$req/torch-cpu.txt" "$req/$lock.txt")
[ "$lock" = dev ] && files+=("$req/openpi-client.txt" "$req/tokenizers-1.txt")
if current "$venv" "${files[@]}"; then
  echo "setup: $venv is up to date with ${files[*]}"
  exit 0
fi
rm -rf "$venv" && python3 -m venv "$venv"
if [ -n "${TORCH_SPEC:-}" ]; then
  # shellcheck disable=SC2086  # the spec may carry pip options (--index-url ...)
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "$compile" $TORCH_SPEC
  locked "$venv" -r "$req/$lock.txt"
else
  locked "$venv" -r "$req/torch-cpu.txt" -r "$req/$lock.txt"
fi
# robo itself, editable; its build backend (setuptools) comes from the lock
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e . >/dev/null
if [ "$lock" = dev ]; then
  # openpi's published client, for the tests that talk to `robo deploy serve` through it unchanged
  # (its pins, e.g. numpy < 2, are not what its protocol module needs), and tokenizers 1.x in a folder
  # of its own beside the locked 0.x, for the test that the instruction encoder reads both APIs
  locked "$venv" -r "$req/openpi-client.txt"
  rm -rf "$venv/tokenizers-1" && locked "$venv" --target "$venv/tokenizers-1" -r "$req/tokenizers-1.txt"
  # headless Chromium, for the tests that open robo's and DVC's pages without a network
  command -v chromium >/dev/null || purpose="the browser tests" apt_install chromium
fi
"$venv/bin/python" -c "import robo" || { echo "setup: robo does not import in $venv" >&2; exit 1; }
stamp "${files[@]}" > "$venv/.robo-setup"
echo "setup: robo installed in $venv from $req/$lock.txt (activate with: . $venv/bin/activate)"
