"""Loads what the CLI wrote (.blend opened; .fbx and .glb imported into an
empty scene by Blender's importers) and prints, as JSON, its armatures, bones
and the rotation keys on each pose bone's F-curves (the most on any channel).

    blender -b --factory-startup --python load_output.py -- FILE    |    python load_output.py FILE
"""
import json
import os
import sys

import bpy

path = (sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])[0]
ext = os.path.splitext(path)[1].lower()
if ext == ".blend":
    bpy.ops.wm.open_mainfile(filepath=path)
else:
    bpy.ops.wm.read_homefile(use_empty=True)
    result = (bpy.ops.import_scene.fbx if ext == ".fbx" else bpy.ops.import_scene.gltf)(filepath=path)
    assert "FINISHED" in result, result


def fcurves(ob):
    adt = ob.animation_data
    if adt is None or adt.action is None:
        return []
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(adt.action, adt.action_slot)
        return list(bag.fcurves) if bag is not None else []
    return list(adt.action.fcurves)


report = {"armatures": {}}
for ob in bpy.data.objects:
    if ob.type != "ARMATURE":
        continue
    keys = {}
    for fc in fcurves(ob):
        if fc.data_path.startswith("pose.bones[") and "rotation" in fc.data_path:
            bone = fc.data_path.split('"')[1]
            keys[bone] = max(keys.get(bone, 0), len(fc.keyframe_points))
    report["armatures"][ob.name] = {"bones": len(ob.pose.bones), "rotation_keys": keys}
print("SLERPKEYS_REPORT " + json.dumps(report))
