#!/usr/bin/env bash
# Every test of Slerp Keys, from a clean clone: set-up, C++ unit tests (and
# again under AddressSanitizer + UBSan), the add-on build, the quatbezier
# pytest suite, the Blender tests in Debian's Blender and in the bpy 4.5 and
# 5.0 modules, the zip install tests, and the UI test in a real window (Xvfb).
# Any failure -- pytest's "no tests ran" (exit 5) included -- fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
CACHE=${SLERP_KEYS_CACHE:-$HOME/.cache/slerp_keys}
BPY_VERSIONS=${SLERP_KEYS_BPY_VERSIONS:-"4.5.15 5.0.1"}
JOBS=$(nproc)
step() { printf '\n==== %s\n' "$*"; }

step "set-up"
./scripts/setup.sh

step "C++ core and module (Release) + unit tests"
cmake -S . -B build -DPython_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j "$JOBS"
ctest --test-dir build --output-on-failure --no-tests=error

step "C++ unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DQUATBEZIER_SANITIZE=ON -DQUATBEZIER_BUILD_PYTHON=OFF >/dev/null
cmake --build build-asan -j "$JOBS"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure --no-tests=error

step "add-on zip (build_addon.py)"
python3 build_addon.py

export SLERP_KEYS_ADDON_DIR="$ROOT/build/stage"
export QUATBEZIER_PATH="$ROOT/build"
BPY_PYTHONS=""
for v in $BPY_VERSIONS; do BPY_PYTHONS="$BPY_PYTHONS${BPY_PYTHONS:+:}$CACHE/bpy-$v/bin/python"; done
export SLERP_KEYS_BPY_PYTHONS="$BPY_PYTHONS"
export SLERP_KEYS_REQUIRE_ALL_BLENDERS=1

step "quatbezier module, the add-on's array logic and build tools (pytest, system Python, no Blender)"
/usr/bin/python3 -m pytest -p no:cacheprovider tests/native tests/addon tests/tools

step "quatbezier module and the add-on's array logic under NumPy 2 (PyPI, same Python ABI)"
"$CACHE/numpy2/bin/python" -m pytest -p no:cacheprovider tests/native tests/addon

step "Blender tests in Debian's Blender $(blender --version 2>/dev/null | head -1 | cut -d' ' -f2)"
blender -b --factory-startup --python-exit-code 1 --python tests/blender/run_in_blender.py -- tests/blender

for v in $BPY_VERSIONS; do
  step "Blender tests in the PyPI bpy module $v"
  "$CACHE/bpy-$v/bin/python" -m pytest -p no:cacheprovider tests/blender
done

step "zip install tests and the UI test in a real Blender window (Xvfb)"
/usr/bin/python3 -m pytest -p no:cacheprovider tests/install

step "all tests passed"
