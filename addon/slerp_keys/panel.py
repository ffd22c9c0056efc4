"""The "Slerp Keys" sidebar panel of the Graph Editor, the Dope Sheet and the
3D View (its Animation tab): the active object's or bone's rotation and keys,
whether it was converted and how, the last run's summary, the options, and
buttons for Convert, Restore Source Keys and Reduce Motion Capture. The
options live in the scene (`scene.slerp_keys`), made from options.py as the
operator's are; the buttons run the operators with them."""
import numbers

import bpy
from bpy.props import BoolProperty, PointerProperty

from . import api, options, overlay, status
from .operators import PRESET_FIELDS, ANIM_OT_slerp_keys, ANIM_OT_slerp_keys_restore, OptionProperties


def _speed_toggled(self, context):
    overlay.redraw()


class SLERPKEYS_PG_settings(OptionProperties, bpy.types.PropertyGroup):
    """The sidebar panel's options (the operator's, saved with the scene)."""
    show_speed: BoolProperty(
        name="Angular Speed", description="Draw the active rotation's angular speed (degrees per frame) in the "
                                          "Graph Editor: now, and before the conversion where it was converted",
        default=False, update=_speed_toggled)
    show_options: BoolProperty(name="Options", default=False)


OPTION_NAMES = tuple(name for name in options.ConvertOptions.__dataclass_fields__ if name != "max_keys")


def _run_buttons(layout, settings, st):
    """Convert, Restore, Reduce Motion Capture: the operators with the panel's
    options (the preset's where the preset says, the panel's range)."""
    col = layout.column(align=True)
    row = col.row(align=True)
    row.scale_y = 1.3
    op = row.operator(ANIM_OT_slerp_keys.bl_idname, text="Convert", icon='IPO_BEZIER')
    for name in OPTION_NAMES:
        setattr(op, name, getattr(settings, name))
    sub = row.row(align=True)
    sub.enabled = bool(st is not None and st.converted)
    sub.operator(ANIM_OT_slerp_keys_restore.bl_idname, text="Restore", icon='LOOP_BACK')
    label, preset = options.PRESETS["REDUCE_MOCAP"]
    op = col.operator(ANIM_OT_slerp_keys.bl_idname, text=label, icon='ARMATURE_DATA')
    for name in OPTION_NAMES:
        setattr(op, name, getattr(preset if name in PRESET_FIELDS else settings, name))


def _number(value):
    """Whether a record's figure is a number the panel can format."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _pair(col, name, value):
    """A label and its value side by side (short lines: the sidebar is narrow)."""
    split = col.split(factor=0.38)
    split.label(text=name)
    split.label(text=value)


def _status_box(layout, st):
    box = layout.box()
    col = box.column(align=True)
    if st is None:
        col.label(text="No active object or bone", icon='INFO')
        return
    col.label(text=st.name, icon='BONE_DATA' if ":" in st.name else 'OBJECT_DATA')
    _pair(col, "Rotation", st.mode.replace('_', ' ').title())
    _pair(col, "Source", f"{st.source_keys} key{'' if st.source_keys == 1 else 's'}")
    if not st.converted:
        _pair(col, "Converted", "no" if st.keys else "no keys")
        return
    s = st.summary
    _pair(col, "Converted", st.options.split(",")[0])
    for part in st.options.split(",")[1:]:
        _pair(col, "", part.strip())
    _pair(col, "Written", f"{s.get('keys_written', st.keys)} keys")
    if st.keys != s.get("keys_written", st.keys):
        _pair(col, "", f"{st.keys} now")
    deviation, frame = s.get("max_deviation_deg"), s.get("deviation_frame", 0)
    if _number(deviation):                            # a damaged record's figure is not drawn (nor raised on)
        _pair(col, "Deviation", f"{deviation:.2g}°")
        if _number(frame):
            _pair(col, "", f"at frame {frame:g}")
    kept = [f"{s[name]} {name}" for name in ("steps", "holds", "cuts", "shaped", "spins", "cycles") if s.get(name)]
    for i, text in enumerate(kept):
        _pair(col, "Kept" if i == 0 else "", text)


def _last_run(layout, st):
    """The last run of this session (api.last_summary): what it was, what it
    did, and whether the active target still shows it (an undo, a restore or
    a conversion since make it history: the box says so rather than stand by
    figures that are no longer true)."""
    summary = api.last_summary
    if not summary:
        return
    col = layout.column(align=True)
    n = len(summary["warnings"])
    warned = f"{n} warning{'s' if n > 1 else ''}: see Info"
    if summary["status"] != "FINISHED":
        col.label(text="Last run: nothing done", icon='CANCEL')
        col.label(text="Why: see Info" if not n else warned, icon='ERROR')
        return
    restored = summary.get("restored")
    if restored is not None:
        col.label(text="Last run: Restore", icon='LOOP_BACK')
        _pair(col, "Restored", f"{len(restored)} rotation{'s' if len(restored) != 1 else ''}")
        _pair(col, "Keys", f"{sum(r['keys'] for r in restored)} source keys")
        stale = st is not None and st.converted and any(r["target"] == st.name for r in restored)
    else:
        col.label(text="Last run: Convert", icon='INFO')
        _pair(col, "Rotations", f"{summary['rotations']}")
        _pair(col, "Read", f"{summary['keys_read']} keys")
        _pair(col, "Written", f"{summary['keys_written']} keys")
        _pair(col, "Deviation", f"{summary['max_deviation_deg']:.2g}°")
        stale = st is not None and not st.converted and any(r["target"] == st.name for r in summary["converted"])
    if stale:
        col.label(text="Undone or changed since", icon='ERROR')
    if n:
        col.label(text=warned, icon='ERROR')


class _SlerpKeysPanel:
    bl_label = "Slerp Keys"
    bl_region_type = 'UI'

    def draw(self, context):
        settings = context.scene.slerp_keys
        st = status.status_of(status.active_thing(context))
        layout = self.layout
        _status_box(layout, st)
        _run_buttons(layout, settings, st)
        layout.prop(settings, "show_speed", icon='GRAPH')
        _last_run(layout, st)
        layout.prop(settings, "show_options", icon='TRIA_DOWN' if settings.show_options else 'TRIA_RIGHT',
                    emboss=False)
        if settings.show_options:
            settings.draw_options(layout.column())


class SLERPKEYS_PT_graph(_SlerpKeysPanel, bpy.types.Panel):
    bl_space_type = 'GRAPH_EDITOR'
    bl_category = "Slerp Keys"


class SLERPKEYS_PT_dopesheet(_SlerpKeysPanel, bpy.types.Panel):
    bl_space_type = 'DOPESHEET_EDITOR'
    bl_category = "Slerp Keys"


class SLERPKEYS_PT_view3d(_SlerpKeysPanel, bpy.types.Panel):
    bl_space_type = 'VIEW_3D'
    bl_category = "Animation"


CLASSES = (SLERPKEYS_PG_settings, SLERPKEYS_PT_graph, SLERPKEYS_PT_dopesheet, SLERPKEYS_PT_view3d)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.slerp_keys = PointerProperty(type=SLERPKEYS_PG_settings)
    overlay.register()


def unregister():
    overlay.unregister()
    del bpy.types.Scene.slerp_keys
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
