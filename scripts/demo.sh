#!/usr/bin/env bash
# The main job on a built-in demo scene, from a clean clone: installs what is
# missing, builds the add-on, and runs real headless Blender. Writes
# out/demo.blend (originals and converted copies, ready to play) and
# out/demo.png (angular speed before and after), and prints a summary table.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
python3 build_addon.py
mkdir -p out
SLERP_KEYS_ADDON_DIR="$PWD/build/stage" \
  blender -b --factory-startup --python-exit-code 1 --python demo/run_demo.py -- out 2>&1 \
  | grep -v -e "^Blender quit" -e "^Read prefs" -e "^$" -e "parsing bvh"
