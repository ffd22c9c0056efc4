#!/usr/bin/env bash
# Installs what Slerp Keys needs and is missing, and nothing else:
#   - Debian packages: Blender (3.4 on Debian 12), a C++ toolchain, CMake, GLM,
#     GoogleTest, NumPy/SciPy/pytest/matplotlib for the system Python that
#     Debian's Blender runs on, Python's venv module, and Xvfb for the UI tests
#     (pybind11 is not among them: build_addon.py installs PyPI's, pinned, into
#     build/);
#   - a virtualenv per PyPI bpy release in scripts/releases.sh (4.5 LTS and 5.0
#     on Python 3.11, 5.2 LTS and 5.3 on Python 3.13), and one with NumPy 2 (the
#     module must work with either NumPy), in $SLERP_KEYS_CACHE (default
#     ~/.cache/slerp_keys), reused when present.
# The Pythons are found the way build_addon.py finds them (python3.X on PATH,
# past a pyenv shim that fails, then pyenv's versions); without a Python 3.13
# it says so and sets up the rest. Safe to run again: it checks before it installs.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/releases.sh

DEBS=(blender xvfb xauth libgl1-mesa-dri g++ libglm-dev googletest libgtest-dev
      python3-dev python3-numpy python3-scipy python3-pytest python3-matplotlib python3-venv)

say() { printf '\n== setup: %s\n' "$*"; }

missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
command -v cmake >/dev/null || missing+=(cmake)
if [ ${#missing[@]} -gt 0 ]; then
  say "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  say "Debian packages already installed"
fi

# find_python X.Y: the first Python X.Y that can make virtualenvs, or nothing
# (build_addon.py then says on stderr what to install).
PYTHON=$(command -v python3 || echo /usr/bin/python3)
find_python() { "$PYTHON" build_addon.py --find-python "$1" || true; }

# venv DIR PYTHON CHECK WHAT PACKAGES...: reuse DIR if its Python passes CHECK
# (a Python snippet that exits 0), else make it afresh with PYTHON and PACKAGES
# from PyPI.
venv() {
  local dir=$1 python=$2 check=$3 what=$4; shift 4
  if "$dir/bin/python" -c "$check" 2>/dev/null; then
    say "$what ready in $dir"
    return
  fi
  say "creating $dir with $what from PyPI (Python $("$python" -c 'import sys; print(sys.version.split()[0])'), $python)"
  rm -rf "$dir"
  "$python" -m venv "$dir"
  "$dir/bin/python" -m pip install -q --disable-pip-version-check "$@"
}

declare -A PY=()
for pv in 3.11 $(for v in $BPY_VERSIONS; do bpy_python "$v"; done); do
  [ -n "${PY[$pv]+set}" ] && continue
  PY[$pv]=$(find_python "$pv")
  [ -z "${PY[$pv]}" ] || say "Python $pv for the venvs: ${PY[$pv]}"
done

mkdir -p "$CACHE"
unset_up=()
for v in $BPY_VERSIONS; do
  pv=$(bpy_python "$v")
  if [ -z "${PY[$pv]}" ]; then unset_up+=("$v (Python $pv)"); continue; fi
  venv "$CACHE/bpy-$v" "${PY[$pv]}" \
    "import bpy, pytest, sys; sys.exit(bpy.app.version_string.split()[0] != '$v')" "bpy $v" "bpy==$v" pytest
done

# NumPy 2 changed the array descriptor layout (pybind11 >= 2.12 reads both);
# the quatbezier tests run under it too, on the Python 3.11 ABI.
[ -n "${PY[3.11]}" ] || { echo "setup: no Python 3.11 that can make virtualenvs: install the Debian package python3.11-venv" >&2; exit 1; }
venv "$CACHE/numpy2" "${PY[3.11]}" \
  "import numpy, scipy, pytest, sys; sys.exit(int(numpy.__version__.split('.')[0]) < 2)" \
  "NumPy 2, SciPy and pytest" "numpy>=2" scipy pytest

if [ ${#unset_up[@]} -gt 0 ]; then
  say "NOT set up: bpy ${unset_up[*]}: no such Python was found (see above);" \
      "install it and run scripts/setup.sh again -- scripts/test.sh fails until then"
fi
