#!/usr/bin/env bash
# Regenerates the README's pictures: the Graph Editor Key menu, the redo
# panel, and the sidebar panel with the angular-speed overlay, taken in a real
# Blender window under Xvfb (the UI test's session), plus the demo plot and
# the benchmark plot if they have been made.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
export BLENDER_USER_SCRIPTS="$tmp/scripts" BLENDER_USER_CONFIG="$tmp/config"
xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate \
  --python tests/install/ui_session.py -- "$(ls dist/slerp_keys-*.zip | tail -1)" "$tmp/shots" >/dev/null 2>&1
mkdir -p docs/images
cp "$tmp/shots/menu_entry_highlighted.png" docs/images/graph_key_menu.png
cp "$tmp/shots/redo_panel.png" docs/images/redo_panel.png
cp "$tmp/shots/panel_overlay.png" docs/images/panel_overlay.png
[ -f out/demo.png ] && cp out/demo.png docs/images/demo.png
blender -b --factory-startup --python-exit-code 1 --python demo/mocap_plot.py -- docs/images/mocap_reduction.png >/dev/null 2>&1
[ -f bench/results/bench.png ] && cp bench/results/bench.png docs/images/bench.png
ls -la docs/images
