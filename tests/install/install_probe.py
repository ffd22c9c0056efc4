"""Runs inside a fresh Blender (binary or bpy module) with temporary user
folders: installs the zip the way a user does, enables it (twice), runs the
operator on a scene, disables it, and prints what it saw as JSON.

    blender -b --factory-startup --python-exit-code 1 --python install_probe.py -- ZIP ROUTE
    python install_probe.py ZIP ROUTE            (bpy module)

ROUTE: legacy (Install from Disk) or extension (4.2+ Extensions).
"""
import json
import sys

import bpy  # first: with the PyPI bpy module, addon_utils exists only once bpy is imported
import addon_utils  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
zip_path, route = args[0], args[1]
MENUS = ("GRAPH_MT_key", "DOPESHEET_MT_key", "VIEW3D_MT_object_animation")


def raise_error(exc):
    raise exc


def menu_entries():
    """How many of our draw functions each menu has."""
    out = {}
    for name in MENUS:
        funcs = getattr(getattr(bpy.types, name).draw, "_draw_funcs", [])
        out[name] = sum(1 for f in funcs if f.__module__.endswith("slerp_keys.ui") and f.__name__ == "menu_entry")
    return out


report = {"blender": bpy.app.version_string, "route": route}
bpy.ops.wm.read_factory_settings(use_empty=True)
if route == "legacy":
    assert bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True) == {"FINISHED"}
    module = "slerp_keys"
    addon_utils.enable(module, default_set=True, handle_error=raise_error)
else:
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                    enable_on_install=True) == {"FINISHED"}
    module = "bl_ext.user_default.slerp_keys"
report["module"] = module
report["enabled"] = module in {a.module for a in bpy.context.preferences.addons}
report["menus_after_enable"] = menu_entries()
addon_utils.enable(module, default_set=True, handle_error=raise_error)   # a second time
report["menus_after_second_enable"] = menu_entries()
report["operator_registered"] = hasattr(bpy.types, "ANIM_OT_slerp_keys")
pkg = sys.modules[module]
report["backend"] = pkg.native.describe()
report["addon_file"] = pkg.__file__
# which compiled module this Blender loaded, if any: file, bytes, and the ABI it runs
import hashlib  # noqa: E402
import sysconfig  # noqa: E402
report["python"] = "%d.%d" % sys.version_info[:2]
report["ext_suffix"] = sysconfig.get_config_var("EXT_SUFFIX")
report["native"] = pkg.native.is_native()
if report["native"]:
    report["native_file"] = pkg.native.curves().__file__
    with open(report["native_file"], "rb") as fh:
        report["native_sha256"] = hashlib.sha256(fh.read()).hexdigest()

# a scene, as a user would have it: one object with quaternion keys, selected
scene = bpy.context.scene
ob = bpy.data.objects.new("Tumbler", None)
scene.collection.objects.link(ob)
ob.rotation_mode = "QUATERNION"
for f, q in ((1, (1, 0, 0, 0)), (12, (0.6, 0.8, 0, 0)), (30, (0, 0, 0.8, 0.6))):
    ob.rotation_quaternion = q
    ob.keyframe_insert("rotation_quaternion", frame=f, group="Object Transforms")
bpy.context.view_layer.objects.active = ob
ob.select_set(True)
report["operator_result"] = sorted(bpy.ops.anim.slerp_keys(interpolation="BEZIER", density="EVERY_STEP"))
if bpy.app.version >= (4, 4, 0):
    from bpy_extras import anim_utils
    fcs = anim_utils.action_get_channelbag_for_slot(ob.animation_data.action, ob.animation_data.action_slot).fcurves
else:
    fcs = ob.animation_data.action.fcurves
report["keys"] = {fc.array_index: [tuple(k.co) for k in fc.keyframe_points] for fc in fcs}

addon_utils.disable(module, default_set=True, handle_error=raise_error)
report["menus_after_disable"] = menu_entries()
report["operator_after_disable"] = hasattr(bpy.types, "ANIM_OT_slerp_keys")
report["prefs_after_disable"] = hasattr(bpy.types, "SLERPKEYS_preferences")

# uninstall, the way the preferences do it: the files go too
import os  # noqa: E402
folder = os.path.dirname(report["addon_file"])
if route == "legacy":
    try:
        bpy.ops.preferences.addon_remove(module="slerp_keys")
    except RuntimeError as e:
        # Blender's own operator ends with context.area.tag_redraw(), after the
        # files are removed; a background session has no area (3.4)
        if "tag_redraw" not in str(e):
            raise
        report["remove_redraw_error"] = True
else:
    repos = bpy.context.preferences.extensions.repos
    index = next(i for i, r in enumerate(repos) if r.module == "user_default")
    bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id="slerp_keys")
report["files_after_uninstall"] = os.path.exists(folder)
report["listed_after_uninstall"] = module in {a.module for a in bpy.context.preferences.addons}
print("SLERPKEYS_REPORT " + json.dumps(report))
