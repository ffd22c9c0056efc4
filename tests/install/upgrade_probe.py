"""Runs inside a fresh Blender: installs the zip V1 (legacy route), enables
it, installs V2 over it in the same session (an upgrade), disables and
enables it, and prints as JSON which submodules run V2's code (V2's modules
end with MARK = 'v2').

    blender -b --factory-startup --python-exit-code 1 --python upgrade_probe.py -- V1 V2
    python upgrade_probe.py V1 V2            (bpy module)
"""
import json
import sys

import bpy  # first: with the PyPI bpy module, addon_utils exists only once bpy is imported
import addon_utils  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
v1, v2 = args[0], args[1]


def raise_error(exc):
    raise exc


bpy.ops.wm.read_factory_settings(use_empty=True)
assert bpy.ops.preferences.addon_install(filepath=v1, overwrite=True) == {"FINISHED"}
addon_utils.enable("slerp_keys", default_set=True, handle_error=raise_error)
assert bpy.ops.preferences.addon_install(filepath=v2, overwrite=True) == {"FINISHED"}
addon_utils.disable("slerp_keys", default_set=True, handle_error=raise_error)
addon_utils.enable("slerp_keys", default_set=True, handle_error=raise_error)
marks = {name.split(".", 1)[1]: getattr(mod, "MARK", "v1") for name, mod in sys.modules.items()
         if name.startswith("slerp_keys.") and mod is not None}
print("SLERPKEYS_REPORT " + json.dumps({"marks": marks}))
