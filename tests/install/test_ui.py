"""The add-on in a real Blender window (Xvfb, software OpenGL), driven by
simulated keyboard events: menu entries present, the operator picked from the
Graph Editor's Key menu, the redo panel, and Ctrl+Z restoring the curves."""
import json
import shutil
import struct
import subprocess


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


def test_operator_from_the_graph_editor_menu_and_undo(built_zip, tmp_path):
    out = tmp_path / "shots"
    res, report = run_session(built_zip, out, tmp_path)
    assert "error" not in report, report["error"]
    assert report["menu_entries"] == {"GRAPH_MT_key": 1, "DOPESHEET_MT_key": 1, "VIEW3D_MT_object_animation": 1}
    assert report["operator_ran"] and report["last_operator"] == "ANIM_OT_slerp_keys"
    assert report["after_keys"] == 4 * 60 and report["before_keys"] == 4 * 4
    assert report["undo_restored"], "Ctrl+Z did not bring back the original curves exactly"
    assert "Info: Slerp Keys (From Keys): 1 target, 1 rotation, 4 keys read, 60 keys written" in res.stdout
    for name in ("graph_key_menu.png", "menu_entry_highlighted.png", "redo_panel.png"):
        assert png_size(out / name) == (1600, 900)
