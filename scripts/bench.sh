#!/usr/bin/env bash
# Every benchmark, in one run: the quatbezier kernel against scipy, and the
# end-to-end runs in Debian's Blender 3.4 and each PyPI bpy release of
# scripts/releases.sh (4.5 LTS, 5.0, 5.2 LTS, 5.3), each on the zip's compiled
# module for its Python (end_to_end.py refuses the NumPy fallback). Writes
# bench/results/{RESULTS.md,bench.png} and the raw JSON. Not a test.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/releases.sh
OUT=bench/results
./scripts/setup.sh
python3 build_addon.py --all-abis >/dev/null
cmake -S . -B build -DPython_EXECUTABLE=/usr/bin/python3 -Dpybind11_DIR="$(python3 build_addon.py --pybind11-cmakedir)" \
  >/dev/null && cmake --build build -j "$(nproc)" >/dev/null
mkdir -p "$OUT"
rm -f "$OUT"/end_to_end-*.json                 # only this run's releases go into the report
export SLERP_KEYS_ADDON_DIR="$PWD/build/stage" QUATBEZIER_PATH="$PWD/build"
echo "== kernel (system Python, Debian's SciPy)"
/usr/bin/python3 bench/kernel.py --json "$OUT/kernel.json" | tee "$OUT/kernel.md"
v=$(blender --version 2>/dev/null | head -1 | cut -d' ' -f2)
echo "== end to end in Debian's Blender $v"
blender -b --factory-startup --python-exit-code 1 --python bench/end_to_end.py -- "$OUT/end_to_end-$v.json" >/dev/null
for v in $BPY_VERSIONS; do
  echo "== end to end in bpy $v"
  "$CACHE/bpy-$v/bin/python" bench/end_to_end.py "$OUT/end_to_end-$v.json" >/dev/null
done
/usr/bin/python3 bench/report.py "$OUT"
cat "$OUT/RESULTS.md"
