#!/usr/bin/env bash
# Installs what Slerp Keys needs and is missing, and nothing else:
#   - Debian packages: Blender (3.4 on Debian 12), a C++ toolchain, CMake, GLM,
#     pybind11, GoogleTest, NumPy/SciPy/pytest/matplotlib for the system Python
#     that Debian's Blender runs on, and Xvfb for the UI tests;
#   - two virtualenvs with the PyPI bpy module (Blender 4.5 LTS and 5.0, cp311)
#     and one with NumPy 2 (the module must work with either NumPy), in
#     $SLERP_KEYS_CACHE (default ~/.cache/slerp_keys), reused when present.
# Safe to run again: it checks before it installs.
set -euo pipefail

BPY_VERSIONS=${SLERP_KEYS_BPY_VERSIONS:-"4.5.15 5.0.1"}
CACHE=${SLERP_KEYS_CACHE:-$HOME/.cache/slerp_keys}
DEBS=(blender xvfb xauth libgl1-mesa-dri g++ libglm-dev pybind11-dev googletest libgtest-dev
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

# A Python 3.11 to make the bpy venvs with (the wheels are cp311).
PY311=""
for c in python3.11 /usr/bin/python3.11; do
  if command -v "$c" >/dev/null && "$c" -c "import venv, ensurepip" 2>/dev/null; then PY311=$(command -v "$c"); break; fi
done
[ -n "$PY311" ] || { echo "setup: no Python 3.11 with venv found (install python3.11-venv)" >&2; exit 1; }

# venv DIR CHECK WHAT PACKAGES...: reuse DIR if its Python passes CHECK (a
# Python snippet that exits 0), else make it afresh with PACKAGES from PyPI.
venv() {
  local dir=$1 check=$2 what=$3; shift 3
  if "$dir/bin/python" -c "$check" 2>/dev/null; then
    say "$what ready in $dir"
    return
  fi
  say "creating $dir with $what from PyPI"
  rm -rf "$dir"
  "$PY311" -m venv "$dir"
  "$dir/bin/python" -m pip install -q --disable-pip-version-check "$@"
}

mkdir -p "$CACHE"
for v in $BPY_VERSIONS; do
  venv "$CACHE/bpy-$v" "import bpy, pytest, sys; sys.exit(bpy.app.version_string.split()[0] != '$v')" \
    "bpy $v" "bpy==$v" pytest
done

# NumPy 2 changed the array descriptor layout that pybind11 2.10 (Debian 12's)
# reads; the quatbezier tests run under it too.
venv "$CACHE/numpy2" "import numpy, scipy, pytest, sys; sys.exit(int(numpy.__version__.split('.')[0]) < 2)" \
  "NumPy 2, SciPy and pytest" "numpy>=2" scipy pytest
