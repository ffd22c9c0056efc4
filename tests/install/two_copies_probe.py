"""Runs inside a fresh Blender 4.2+ (bpy module or binary): enables the zip
as a legacy add-on, then installs and enables the same zip as an
extension (a user moving from one route to the other), and prints as JSON
what is enabled, which copy owns the operator, whether it still runs, and
whether disabling and enabling the copies goes without errors.

    python two_copies_probe.py ZIP
"""
import json
import sys

import bpy  # first: with the PyPI bpy module, addon_utils exists only once bpy is imported
import addon_utils  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
zip_path = args[0]
errors = []


def note(exc):
    errors.append(f"{type(exc).__name__}: {exc}")


def enabled():
    return sorted(a.module for a in bpy.context.preferences.addons if a.module.endswith("slerp_keys"))


bpy.ops.wm.read_factory_settings(use_empty=True)
report = {}
assert bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True) == {"FINISHED"}
addon_utils.enable("slerp_keys", default_set=True, handle_error=note)
try:
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=False)
except Exception as e:  # noqa: BLE001  (what Blender says is the report)
    note(e)
addon_utils.enable("bl_ext.user_default.slerp_keys", default_set=True, handle_error=note)
report["enable_errors"] = list(errors)
report["enabled"] = enabled()
report["operator_module"] = bpy.types.ANIM_OT_slerp_keys.__module__
ob = bpy.data.objects.new("T", None)
bpy.context.scene.collection.objects.link(ob)
ob.rotation_mode = "QUATERNION"
for f, q in ((1, (1, 0, 0, 0)), (12, (0.6, 0.8, 0, 0))):
    ob.rotation_quaternion = q
    ob.keyframe_insert("rotation_quaternion", frame=f)
bpy.context.view_layer.objects.active = ob
ob.select_set(True)
report["operator"] = sorted(bpy.ops.anim.slerp_keys())
del errors[:]
for module in report["enabled"]:
    addon_utils.disable(module, default_set=True, handle_error=note)
report["disable_errors"] = list(errors)
report["left_registered"] = hasattr(bpy.types, "ANIM_OT_slerp_keys") or hasattr(bpy.types.Scene, "slerp_keys")
print("SLERPKEYS_REPORT " + json.dumps(report))
