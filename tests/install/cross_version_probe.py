"""Converts a scene in one Blender and saves it (write FILE), or opens such
a file in another and restores it (read FILE), with the staged add-on
($SLERP_KEYS_ADDON_DIR): a conversion made in Blender 3.4 must restore in
4.4+, whose slotted actions open 3.4's actions in a "Legacy Slot" and whose
added keys are GENERATED where 3.4's are BREAKDOWN. Prints JSON.

    blender -b --factory-startup --python-exit-code 1 --python cross_version_probe.py -- write FILE
    python cross_version_probe.py read FILE            (bpy module)
    blender ... cross_version_probe.py -- older FILE   (a 4.4+ file in Blender 3.4: both refused)
"""
import json
import os
import pathlib
import sys

import bpy

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, os.environ["SLERP_KEYS_ADDON_DIR"])
sys.path.insert(0, str(ROOT / "demo"))
import scenes  # noqa: E402
import slerp_keys  # noqa: E402

slerp_keys.register()
args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
how, path = args[0], args[1]


def frames(ob):
    return [[k.co[0] for k in fc.keyframe_points] for fc in scenes.curves_of(ob, "rotation_euler")]


report = {"blender": bpy.app.version_string}
if how == "write":
    scenes.empty_scene()
    ob = scenes.add_empty("E", "XYZ")
    for f, e in ((1, (0, 0, 0)), (10, (0.6, -0.3, 1.2)), (20, (-0.4, 0.9, 0.3)), (40, (1.0, 0.1, 0.4))):
        scenes.key(ob, "rotation_euler", f, e)
    report["source"] = frames(ob)
    report["convert"] = slerp_keys.api.convert([ob])["status"]
    report["converted"] = frames(ob)
    bpy.ops.wm.save_as_mainfile(filepath=path)
elif how == "read":
    bpy.ops.wm.open_mainfile(filepath=path)
    ob = bpy.data.objects["E"]
    s = slerp_keys.api.restore([ob])
    report.update(restore=s["status"], message=s["message"], restored=frames(ob))
else:                       # "older": a Blender before 4.4 opens a 4.4+ file: neither converts nor restores
    bpy.ops.wm.open_mainfile(filepath=path)
    ob = bpy.data.objects["E"]
    before = frames(ob)
    runs = {"convert": slerp_keys.api.convert([ob], interpolation="SQUAD"), "restore": slerp_keys.api.restore([ob])}
    report.update({name: s["status"] for name, s in runs.items()}, messages=[s["message"] for s in runs.values()],
                  before=before, after=frames(ob))
print("SLERPKEYS_REPORT " + json.dumps(report))
