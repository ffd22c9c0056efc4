"""The operator anim.slerp_keys: a thin layer over api.convert."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty

from . import api


class ANIM_OT_slerp_keys(bpy.types.Operator):
    """Replace the rotation keys of the selected objects or pose bones by keys on a true quaternion curve"""
    bl_idname = "anim.slerp_keys"
    bl_label = "Slerp Rotation Keys"
    bl_options = {'REGISTER', 'UNDO'}

    interpolation: EnumProperty(
        name="Interpolation",
        items=(('SLERP', "Slerp", "Piecewise spherical linear: constant speed between keys, corners at keys"),
               ('BEZIER', "Bezier", "Shoemake's spherical Bezier: smooth (C1) through every key"),
               ('SQUAD', "Squad", "Spherical quadrangle: cheaper, smooth only for evenly spaced keys")),
        default='BEZIER')
    frame_step: FloatProperty(
        name="Frame Step", description="Frames between written keys (sub-frames allowed)",
        default=1.0, min=0.01, soft_max=10.0, step=10, precision=2)
    frame_range: EnumProperty(
        name="Frame Range",
        items=(('KEYS', "Keys", "Each target from its first to its last rotation key"),
               ('SCENE', "Scene", "The scene's frame range"),
               ('CUSTOM', "Custom", "From Start to End below")),
        default='KEYS')
    frame_start: FloatProperty(name="Start", default=1.0)
    frame_end: FloatProperty(name="End", default=250.0)
    output: EnumProperty(
        name="Output",
        items=(('KEEP', "Keep Rotation Mode", "Write back in each target's own rotation mode "
                "(Euler stays Euler of its order, made continuous; axis-angle stays axis-angle)"),
               ('QUATERNION', "Quaternion", "Switch targets to quaternion mode and replace their rotation "
                "curves by quaternion curves")),
        default='KEEP')
    density: EnumProperty(
        name="Keys",
        items=(('EVERY_STEP', "Every Step", "A key every Frame Step, with exact handles"),
               ('ADAPTIVE', "Adaptive", "The fewest keys that stay within Tolerance of the curve")),
        default='EVERY_STEP')
    tolerance: FloatProperty(
        name="Tolerance", description="Largest angle Adaptive keys may deviate from the curve, degrees",
        default=0.1, min=1e-4, soft_max=5.0, precision=3)
    keep_source_keys: BoolProperty(
        name="Keep Source Keys", description="Every frame that had a rotation key keeps one", default=True)

    @classmethod
    def poll(cls, context):
        if context.mode not in ('OBJECT', 'POSE'):
            cls.poll_message_set("Works in Object Mode and Pose Mode")
            return False
        if not api.targets_from_context(context):
            cls.poll_message_set("Select the objects (or, in Pose Mode, the bones) to convert")
            return False
        return True

    def invoke(self, context, event):
        scene = context.scene
        if self.frame_range != 'CUSTOM':
            self.frame_start, self.frame_end = scene.frame_start, scene.frame_end
        return self.execute(context)

    def draw(self, context):
        layout = self.layout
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
            layout.prop(self, "tolerance")
        layout.prop(self, "keep_source_keys")

    def execute(self, context):
        try:
            summary = api.convert(
                None, interpolation=self.interpolation, frame_step=self.frame_step,
                frame_range=self.frame_range, frame_start=self.frame_start, frame_end=self.frame_end,
                output=self.output, density=self.density, tolerance=self.tolerance,
                keep_source_keys=self.keep_source_keys, context=context)
        except (ValueError, api.ConvertError) as e:
            self.report({'ERROR'}, str(e))
            return {'CANCELLED'}
        for line in summary["warnings"]:
            self.report({'WARNING'}, line)
        if summary["status"] != 'FINISHED':
            self.report({'WARNING'}, summary["message"])
            return {'CANCELLED'}
        self.report({'INFO'}, summary["message"])
        return {'FINISHED'}
