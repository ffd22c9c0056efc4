#!/usr/bin/env bash
# Every test of Slerp Keys, from a clean clone: set-up, the add-on zip (a
# compiled module for every supported Python ABI, or the run fails), C++ unit
# tests (and again under AddressSanitizer + UBSan), the bpy-free pytest suites
# (system NumPy 1, NumPy 2, and both again with NumPy's AVX2/AVX-512 dispatch
# off), the whole Blender suite in Debian's Blender 3.4 and in each PyPI bpy
# release of scripts/releases.sh (4.5 LTS, 5.0, 5.2 LTS, 5.3) on the compiled
# module (tests/tools/native_only.py stops a suite that would run the NumPy
# fallback), the zip install tests (legacy and extension routes), the CLI
# tests and the UI test in a real window (Xvfb) in each of them.
# Any failure -- pytest's "no tests ran" (exit 5) included -- fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
. scripts/releases.sh
JOBS=$(nproc)
START=$SECONDS
elapsed() { local s=$((SECONDS - START)); printf '%dm%02ds' $((s / 60)) $((s % 60)); }
step() { printf '\n==== %s  [%s]\n' "$*" "$(elapsed)"; }
# pt COMMAND...: a pytest run; "no tests ran" (5) fails like any failure, by name
pt() {
  local rc=0
  "$@" || rc=$?
  if [ "$rc" -eq 5 ]; then echo "test.sh: pytest ran no tests: $*" >&2; fi
  if [ "$rc" -ne 0 ]; then exit "$rc"; fi
}

step "set-up"
./scripts/setup.sh
for v in $BPY_VERSIONS; do
  [ -x "$CACHE/bpy-$v/bin/python" ] || { echo "test.sh: bpy $v is not set up in $CACHE/bpy-$v (setup.sh said why)" >&2; exit 1; }
done

step "add-on zip (build_addon.py: every supported ABI, or fail)"
python3 build_addon.py --all-abis
PYBIND11_DIR=$(python3 build_addon.py --pybind11-cmakedir)

step "C++ core and module (Release, pybind11 from $PYBIND11_DIR) + unit tests"
cmake -S . -B build -DPython_EXECUTABLE=/usr/bin/python3 -Dpybind11_DIR="$PYBIND11_DIR" >/dev/null
cmake --build build -j "$JOBS"
ctest --test-dir build --output-on-failure --no-tests=error

step "C++ unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DQUATBEZIER_SANITIZE=ON -DQUATBEZIER_BUILD_PYTHON=OFF >/dev/null
cmake --build build-asan -j "$JOBS"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure --no-tests=error

export SLERP_KEYS_ADDON_DIR="$ROOT/build/stage"
export QUATBEZIER_PATH="$ROOT/build"
BPY_PYTHONS=""
for v in $BPY_VERSIONS; do BPY_PYTHONS="$BPY_PYTHONS${BPY_PYTHONS:+:}$CACHE/bpy-$v/bin/python"; done
export SLERP_KEYS_BPY_PYTHONS="$BPY_PYTHONS"
export SLERP_KEYS_REQUIRE_ALL_BLENDERS=1

step "quatbezier module, the add-on's array logic and build tools (pytest, system Python, no Blender)"
pt /usr/bin/python3 -m pytest -p no:cacheprovider tests/native tests/addon tests/tools

step "quatbezier module and the add-on's array logic under NumPy 2 (PyPI, same Python ABI)"
pt "$CACHE/numpy2/bin/python" -m pytest -p no:cacheprovider tests/native tests/addon

for py in /usr/bin/python3 "$CACHE/numpy2/bin/python"; do
  off=$("$py" scripts/npy_no_avx.py)
  step "the same without NumPy's AVX2/AVX-512 kernels ($py: NPY_DISABLE_CPU_FEATURES=\"$off\")"
  NPY_DISABLE_CPU_FEATURES="$off" "$py" scripts/npy_no_avx.py --check
  NPY_DISABLE_CPU_FEATURES="$off" pt "$py" -m pytest -p no:cacheprovider tests/native tests/addon
done

# native_only (tests/tools) stops a Blender suite before its first test unless
# the staged add-on loaded its compiled module for that Blender's Python.
step "Blender tests in Debian's Blender $(blender --version 2>/dev/null | head -1 | cut -d' ' -f2)"
PYTHONPATH="$ROOT/tests/tools" pt blender -b --factory-startup --python-exit-code 1 \
  --python tests/blender/run_in_blender.py -- -p native_only tests/blender

for v in $BPY_VERSIONS; do
  step "Blender tests in the PyPI bpy module $v (Python $(bpy_python "$v"))"
  PYTHONPATH="$ROOT/tests/tools" pt "$CACHE/bpy-$v/bin/python" -m pytest -p no:cacheprovider -p native_only tests/blender
done

step "zip install tests (legacy and extension routes), CLI tests, each in every Blender; the UI test (Xvfb)"
pt /usr/bin/python3 -m pytest -p no:cacheprovider tests/install

step "all tests passed in $(elapsed)"
