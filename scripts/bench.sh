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
NEWEST_BPY=${BPY_VERSIONS##* }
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
DEBIAN_BLENDER=$v
echo "== end to end in Debian's Blender $v"
blender -b --factory-startup --python-exit-code 1 --python bench/end_to_end.py -- "$OUT/end_to_end-$v.json" >/dev/null
for v in $BPY_VERSIONS; do
  echo "== end to end in bpy $v"
  "$CACHE/bpy-$v/bin/python" bench/end_to_end.py "$OUT/end_to_end-$v.json" >/dev/null
done
rm -f "$OUT"/panel-*.json
echo "== the sidebar panel and the overlay: in a window in Debian's Blender (Xvfb), headless in bpy $NEWEST_BPY"
xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate --python-exit-code 1 \
  --python bench/panel.py -- "$OUT/panel-$DEBIAN_BLENDER.json" --window >/dev/null
"$CACHE/bpy-$NEWEST_BPY/bin/python" bench/panel.py "$OUT/panel-$NEWEST_BPY.json" >/dev/null
rm -f "$OUT"/mocap-*.json
echo "== mocap reduction against Decimate and Clean: in a window in Debian's Blender (Xvfb), headless in bpy $NEWEST_BPY"
xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --python bench/mocap.py -- "$OUT/mocap-$DEBIAN_BLENDER.json" \
  --window >/dev/null
"$CACHE/bpy-$NEWEST_BPY/bin/python" bench/mocap.py "$OUT/mocap-$NEWEST_BPY.json" >/dev/null
/usr/bin/python3 bench/report.py "$OUT"
cat "$OUT/RESULTS.md"
