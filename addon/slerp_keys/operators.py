"""The operators anim.slerp_keys and anim.slerp_keys_restore: thin layers
over api.convert and api.restore. The properties are made from options.py,
the one record of what a conversion can be asked."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from . import api, options

_DEFAULTS = options.ConvertOptions()


def _enum(name, label, choices, description=""):
    return EnumProperty(name=label, description=description, items=choices, default=getattr(_DEFAULTS, name))


def _report(op, summary):
    for line in summary["warnings"]:
        if line not in summary["message"]:        # a refusal's reasons are its message already
            op.report({'WARNING'}, line)
    if summary["status"] != 'FINISHED':
        op.report({'WARNING'}, summary["message"])
        return {'CANCELLED'}
    op.report({'INFO'}, summary["message"])
    return {'FINISHED'}


def _poll(cls, context):
    if context.mode not in ('OBJECT', 'POSE'):
        cls.poll_message_set("Works in Object Mode and Pose Mode")
        return False
    if not api.targets_from_context(context):
        cls.poll_message_set("Select the objects (or, in Pose Mode, the bones) to convert")
        return False
    return True


class OptionProperties:
    """The options of a conversion as Blender properties, made from
    options.py: the operator's, and the sidebar panel's settings (a mixin:
    Blender registers the annotations of a class's bases too)."""
    interpolation: _enum("interpolation", "Interpolation", options.INTERPOLATIONS)
    frame_step: FloatProperty(
        name="Frame Step", description="Frames between written keys (sub-frames allowed)",
        default=_DEFAULTS.frame_step, min=options.MIN_FRAME_STEP, soft_max=10.0, step=10, precision=2)
    frame_range: _enum("frame_range", "Frame Range", options.FRAME_RANGES)
    frame_start: FloatProperty(name="Start", default=1.0)
    frame_end: FloatProperty(name="End", default=250.0)
    output: _enum("output", "Output", options.OUTPUTS)
    density: _enum("density", "Keys", options.DENSITIES)
    tolerance: FloatProperty(
        name="Tolerance", description="Largest angle Adaptive keys may deviate from the curve, degrees",
        default=_DEFAULTS.tolerance, min=1e-4, soft_max=5.0, precision=3)
    tolerance_mode: _enum("tolerance_mode", "Tolerance Mode", options.TOLERANCE_MODES,
                          "What Adaptive's tolerance bounds: each rotation's angle, or how far bones move")
    distance: FloatProperty(
        name="Distance", description="Largest distance points around each bone may move (parents' errors "
                                     "included), scene units", default=_DEFAULTS.distance, min=1e-6, soft_max=1.0,
        precision=4, subtype='DISTANCE', unit='LENGTH')
    location: _enum("location", "Location", options.LOCATIONS,
                    "Rotation only, or the targets' location curves (root motion) reduced in the same pass")
    keep_source_keys: BoolProperty(
        name="Keep Source Keys", description="Every frame that had a rotation key keeps one",
        default=_DEFAULTS.keep_source_keys)
    shaped_segments: _enum("shaped_segments", "Shaped Segments", options.SHAPED_SEGMENTS,
                           "What happens to segments with easing or hand-set handles")
    ends: _enum("ends", "Ends", options.ENDS, "How the curve leaves the first key and reaches the last")

    def draw_options(self, layout):
        """The options, as the redo panel and the sidebar show them."""
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(self, "interpolation")
        layout.prop(self, "output")
        layout.prop(self, "frame_range")
        if self.frame_range == 'CUSTOM':
            col = layout.column(align=True)
            col.prop(self, "frame_start")
            col.prop(self, "frame_end")
        layout.prop(self, "frame_step")
        layout.prop(self, "density")
        if self.density == 'ADAPTIVE':
            layout.prop(self, "tolerance_mode")
            layout.prop(self, "distance" if self.tolerance_mode == 'DISTANCE' else "tolerance")
        layout.prop(self, "keep_source_keys")
        if self.density == 'ADAPTIVE':
            layout.prop(self, "location")
            if self.location == 'REDUCE' and self.tolerance_mode != 'DISTANCE':
                layout.prop(self, "distance")
        layout.prop(self, "shaped_segments")
        layout.prop(self, "ends")

    def convert_options(self):
        """The ConvertOptions these properties say."""
        return options.build(None, **{name: getattr(self, name) for name in options.ConvertOptions.__dataclass_fields__
                                      if name != "max_keys" or hasattr(self, name)})


class ANIM_OT_slerp_keys(OptionProperties, bpy.types.Operator):
    """Replace the rotation keys of the selected objects or pose bones by keys on a true quaternion curve"""
    bl_idname = "anim.slerp_keys"
    bl_label = "Slerp Rotation Keys"
    bl_options = {'REGISTER', 'UNDO', 'PRESET'}

    max_keys: IntProperty(
        name="Max Keys", description="Refuse a rotation that would take more keys than this (channels counted)",
        default=_DEFAULTS.max_keys, min=1, options={'HIDDEN'})

    @classmethod
    def poll(cls, context):
        return _poll(cls, context)

    def invoke(self, context, event):
        scene = context.scene
        if self.frame_range != 'CUSTOM':
            self.frame_start, self.frame_end = scene.frame_start, scene.frame_end
        return self.execute(context)

    def draw(self, context):
        self.draw_options(self.layout)

    def execute(self, context):
        try:
            summary = api.convert(None, self.convert_options(), context=context)
        except (ValueError, api.ConvertError) as e:
            self.report({'ERROR'}, str(e))
            return {'CANCELLED'}
        return _report(self, summary)


class ANIM_OT_slerp_keys_restore(bpy.types.Operator):
    """Give the selected converted rotations their source keys back (with their own interpolation and handles) and remove the keys the conversion added"""
    bl_idname = "anim.slerp_keys_restore"
    bl_label = "Restore Source Keys"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _poll(cls, context)

    def execute(self, context):
        try:
            summary = api.restore(None, context=context)
        except api.ConvertError as e:
            self.report({'ERROR'}, str(e))
            return {'CANCELLED'}
        return _report(self, summary)


# --- the presets of the redo panel ---------------------------------------------------

PRESET_FIELDS = ("interpolation", "frame_step", "output", "density", "tolerance", "tolerance_mode", "distance",
                  "location", "keep_source_keys", "shaped_segments", "ends")


PRESET_MARK = "# Slerp Keys' own preset: rewritten when the add-on's changes (save yours under another name)"


def preset_text(opts):
    """A Blender operator preset (a script run on the redo panel's operator) setting these options."""
    lines = [PRESET_MARK, "import bpy", "op = bpy.context.active_operator"]
    lines += [f"op.{name} = {getattr(opts, name)!r}" for name in PRESET_FIELDS]
    return "\n".join(lines) + "\n"


def install_presets():
    """Puts the add-on's presets (options.PRESETS) in the user's preset
    folder of anim.slerp_keys, where the redo panel's preset menu finds them.
    A file there that does not start with PRESET_MARK is the user's, and
    left alone."""
    try:
        folder = bpy.utils.user_resource('SCRIPTS', path="presets/operator/anim.slerp_keys", create=True)
    except (OSError, ValueError, TypeError):
        return              # a read-only configuration: the presets are in the sidebar panel too
    import os
    for label, opts in options.PRESETS.values():
        path = os.path.join(folder, label + ".py")
        text = preset_text(opts)
        try:
            if os.path.exists(path):
                with open(path, encoding="utf-8") as fh:
                    old = fh.read()
                if old == text or not old.startswith(PRESET_MARK):
                    continue
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError:
            return
