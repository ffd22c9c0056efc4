"""The add-on in a real Blender window (Xvfb, software OpenGL), driven by
simulated keyboard and mouse events: menu entries present, the operator
picked from the Graph Editor's Key menu, the redo panel, Ctrl+Z restoring the
curves; the sidebar panel's status before and after a conversion and after
a restore, its buttons running the operators with its options, the
angular-speed overlay switched on, the active object changed."""
import json
import shutil
import struct
import subprocess

import pytest

from conftest import ROOT, require, user_env

SESSION = ROOT / "tests" / "install" / "ui_session.py"


def png_size(path):
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def run_session(built_zip, out, tmp_path):
    blender = require(shutil.which("blender"), "Debian's Blender")
    xvfb = require(shutil.which("xvfb-run"), "xvfb-run")
    cmd = [xvfb, "-a", "-s", "-screen 0 1600x900x24", blender, "--factory-startup", "--enable-event-simulate",
           "--python-exit-code", "1", "--python", str(SESSION), "--", str(built_zip), str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, env=user_env(tmp_path), timeout=300, cwd=tmp_path)
    report_file = out / "ui_report.json"
    assert report_file.is_file(), res.stdout[-3000:] + res.stderr[-3000:]
    return res, json.loads(report_file.read_text())


def test_the_add_on_in_a_window(built_zip, tmp_path):
    out = tmp_path / "shots"
    res, report = run_session(built_zip, out, tmp_path)
    assert "error" not in report, report["error"]
    assert "Traceback" not in res.stderr, res.stderr[-3000:]       # no draw callback or panel raised
    assert report["menu_entries"] == {"GRAPH_MT_key": 1, "DOPESHEET_MT_key": 1, "VIEW3D_MT_object_animation": 1}
    assert report["operator_ran"] and report["last_operator"] == "ANIM_OT_slerp_keys"
    # the defaults: ADAPTIVE within 0.1 deg, the source keys kept: a few keys an animator can edit, not a bake
    per_channel = report["after_keys"] // 4
    assert report["before_keys"] == 4 * 4 and report["after_keys"] == 4 * per_channel and 4 < per_channel < 60 / 3
    assert report["undo_restored"], "Ctrl+Z did not bring back the original curves exactly"
    assert f"Info: Slerp Keys (From Keys): 1 target, 1 rotation, 4 keys read, {per_channel} keys written" in res.stdout
    for name in ("graph_key_menu.png", "menu_entry_highlighted.png", "redo_panel.png"):
        assert png_size(out / name) == (1600, 900)
    # the sidebar panel: its status before, after a conversion, after a restore
    assert report["tab_found"]
    assert report["panel_before"] == ["Tumbler", "Rotation", "Quaternion", "Source", "4 keys", "Converted", "no"]
    converted = report["panel_converted"]
    assert converted[:7] == ["Tumbler", "Rotation", "Quaternion", "Source", "4 keys", "Converted", "From Keys"]
    assert "Written" in converted and converted[converted.index("Written") + 1] == f"{per_channel} keys"
    assert "Deviation" in converted
    assert report["panel_restored"] == report["panel_before"]
    # its "Last run" box: what the run was, and whether the active target still shows it
    assert report["panel_converted_last_run"][:1] == ["Last run: Convert"]
    assert report["panel_restored_last_run"][:1] == ["Last run: Restore"]
    assert "Undone or changed since" not in report["panel_mocap_last_run"]
    assert report["panel_undone"][5:] == ["Converted", "no"], report["panel_undone"]
    assert "Undone or changed since" in report["panel_undone_last_run"], report["panel_undone_last_run"]
    # its buttons run the operators with the panel's options (or the preset's)
    assert report["clicked"] == ["convert", "speed_toggle", "restore", "mocap"]
    convert = report["after_convert"]
    assert convert["operator"] == "ANIM_OT_slerp_keys" and convert["keys"] == 4 * per_channel
    assert convert["props"]["interpolation"] == "FROM_KEYS" and convert["props"]["density"] == "ADAPTIVE"
    assert convert["props"]["tolerance"] == pytest.approx(0.1) and convert["props"]["keep_source_keys"] is True
    assert report["after_restore"] == {"operator": "ANIM_OT_slerp_keys_restore", "props": {}, "keys": 4 * 4}
    mocap = report["after_mocap"]["props"]
    assert (mocap["interpolation"], mocap["density"], mocap["keep_source_keys"]) == ("BEZIER", "ADAPTIVE", False)
    assert mocap["tolerance"] == pytest.approx(0.5) and report["after_mocap"]["keys"] < 4 * 60
    # the overlay switched on by its toggle, and drawn
    assert report["speed_toggle_copied"].endswith("slerp_keys.show_speed") and report["show_speed"]
    assert report["overlay_drawn"] > 0 and report["overlay_before_line"]
    for name in ("panel_before.png", "panel_overlay.png", "other_active.png", "overlay_back.png"):
        assert png_size(out / name) == (1600, 900)
