"""Slerp Keys: rotation keys on true quaternion curves.

Turns the rotation F-curves of the selected objects and pose bones into keys
that follow piecewise slerp, Shoemake's spherical Bezier or squad, computed
by the compiled `quatbezier` module (or its NumPy fallback).

Layout: options (the one options record), api (convert, restore: gather ->
plan -> write), gather and write (the bpy phases), animdata (where F-curves
live, per Blender release), source, plan, record, rotations, quaternion and
reduce_numpy (array logic, no bpy), native (loads quatbezier), curves_numpy
(the fallback), operators, panel, status, overlay, speed and ui (Blender
UI: the sidebar panel, the Graph Editor's angular-speed overlay, menus), cli
(command line).
"""

bl_info = {
    "name": "Slerp Keys",
    "author": "Slerp Keys developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Graph Editor / Dope Sheet > Key and Sidebar > Slerp Keys; 3D View > Object (or Pose) > "
                "Animation and Sidebar > Animation",
    "description": "Rotation keys on true quaternion curves: slerp, spherical Bezier, squad",
    "doc_url": "https://example.invalid/slerp-keys",
    "category": "Animation",
}

try:
    import bpy
except ImportError:   # imported outside Blender (plain pytest): the array logic only
    bpy = None

if bpy is not None:
    if "api" in locals():  # add-on reload (F3 > Reload Scripts, an upgrade): every submodule, imports first
        import importlib
        for _name in ("quaternion", "rotations", "reduce_numpy", "curves_numpy", "native", "options", "source",
                      "distance", "location", "plan", "record", "animdata", "gather", "write", "api", "speed",
                      "status", "overlay", "operators", "panel", "ui", "batch", "cli"):
            if _name in locals():     # batch and cli only once the command line ran in this session
                importlib.reload(locals()[_name])

    from . import (animdata, api, curves_numpy, distance, gather, location, native, operators,  # noqa: F401
                   options, overlay, panel, plan, quaternion, record, reduce_numpy, rotations, source, speed,
                   status, ui, write)

    class SLERPKEYS_preferences(bpy.types.AddonPreferences):
        bl_idname = __package__

        def draw(self, context):
            layout = self.layout
            layout.label(text=f"Curves computed by: {native.describe()}",
                         icon='CHECKMARK' if native.is_native() else 'INFO')
            if native.notice():
                col = layout.column()
                for line in _wrap(native.notice(), 90):
                    col.label(text=line)

    _classes = (operators.ANIM_OT_slerp_keys, operators.ANIM_OT_slerp_keys_restore, SLERPKEYS_preferences)
    _register_classes, _unregister_classes = bpy.utils.register_classes_factory(_classes)

    def _other_copy():
        """The package of another enabled copy of Slerp Keys (the legacy
        add-on and the extension of one zip register the same operators and
        scene settings: disabling one would break the other), or None."""
        cls = getattr(bpy.types, "ANIM_OT_slerp_keys", None)
        module = getattr(cls, "__module__", "") if cls is not None else ""
        return module.rsplit(".", 1)[0] if module and not module.startswith(__package__ + ".") else None

    def register():
        other = _other_copy()
        if other:
            raise RuntimeError(f"Slerp Keys is already enabled as '{other}': disable that copy first (one copy "
                               "at a time: the add-on and the extension of one zip register the same operators)")
        _register_classes()
        panel.register()
        ui.register()
        operators.install_presets()

    def unregister():
        ui.unregister()
        panel.unregister()
        _unregister_classes()


def _wrap(text, width):
    words, line, out = text.split(), "", []
    for w in words:
        if len(line) + len(w) + 1 > width:
            out.append(line)
            line = w
        else:
            line = f"{line} {w}".strip()
    return out + [line]
