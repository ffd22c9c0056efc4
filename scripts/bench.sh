#!/usr/bin/env bash
# Every benchmark, in one run: the quatbezier kernel against scipy, and the
# end-to-end runs in Debian's Blender and the bpy 4.5 and 5.0 modules. Writes
# bench/results/{RESULTS.md,bench.png} and the raw JSON. Not a test.
set -euo pipefail
cd "$(dirname "$0")/.."
CACHE=${SLERP_KEYS_CACHE:-$HOME/.cache/slerp_keys}
BPY_VERSIONS=${SLERP_KEYS_BPY_VERSIONS:-"4.5.15 5.0.1"}
OUT=bench/results
./scripts/setup.sh
cmake -S . -B build -DPython_EXECUTABLE=/usr/bin/python3 >/dev/null && cmake --build build -j "$(nproc)" >/dev/null
python3 build_addon.py >/dev/null
mkdir -p "$OUT"
export SLERP_KEYS_ADDON_DIR="$PWD/build/stage" QUATBEZIER_PATH="$PWD/build"
echo "== kernel (system Python, Debian's SciPy)"
/usr/bin/python3 bench/kernel.py --json "$OUT/kernel.json" | tee "$OUT/kernel.md"
echo "== end to end in Debian's Blender"
blender -b --factory-startup --python-exit-code 1 --python bench/end_to_end.py -- "$OUT/end_to_end-3.json" >/dev/null
for v in $BPY_VERSIONS; do
  echo "== end to end in bpy $v"
  "$CACHE/bpy-$v/bin/python" bench/end_to_end.py "$OUT/end_to_end-$v.json" >/dev/null
done
/usr/bin/python3 bench/report.py "$OUT"
cat "$OUT/RESULTS.md"
