"""Prints, as JSON, how many keys each rotation F-curve of a .blend has.

    blender -b FILE.blend --python inspect_keys.py      |    python inspect_keys.py FILE.blend
"""
import json
import sys

import bpy

if bpy.app.background and len(sys.argv) > 1 and sys.argv[-1].endswith(".blend") and not bpy.data.filepath:
    bpy.ops.wm.open_mainfile(filepath=sys.argv[-1])
counts = {}
for ob in bpy.data.objects:
    adt = ob.animation_data
    if adt is None or adt.action is None:
        continue
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        fcs = anim_utils.action_get_channelbag_for_slot(adt.action, adt.action_slot).fcurves
    else:
        fcs = adt.action.fcurves
    for fc in fcs:
        if "rotation" in fc.data_path:
            counts[f"{ob.name}|{fc.data_path}|{fc.array_index}"] = len(fc.keyframe_points)
print("SLERPKEYS_REPORT " + json.dumps({"counts": counts, "modes": {ob.name: ob.rotation_mode for ob in bpy.data.objects}}))
