"""Saves a small scene for the command-line tests: two keyed objects, an
armature with two keyed bones, and one named like an FBX namespace
("Char:Rig") with a bone whose name has a comma.

    blender -b --factory-startup --python make_scene.py -- OUT.blend [--dash]
    python make_scene.py OUT.blend [--dash]       (bpy module; --dash: an object "-Neg" too;
                                                   --empty: a scene without objects)
"""
import pathlib
import sys

import bpy

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "demo"))
import scenes  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
out = args[0]
scenes.empty_scene()
if "--empty" in args[1:]:
    bpy.ops.wm.save_as_mainfile(filepath=out)
    sys.exit(0)
scenes.tumbler()
scenes.spinner()
if "--dash" in args[1:]:          # an object whose name starts with "-", as a command line takes it badly
    scenes.spinner("-Neg")
arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
bpy.context.scene.collection.objects.link(arm)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode="EDIT")
for i, name in enumerate(("Hip", "Knee")):
    b = arm.data.edit_bones.new(name)
    b.head, b.tail = (i, 0, 0), (i, 0, 1)
bpy.ops.object.mode_set(mode="OBJECT")
for pb in arm.pose.bones:
    pb.rotation_mode = "QUATERNION"
    for f, q in ((1, (1, 0, 0, 0)), (15, (0.8, 0.6, 0, 0)), (30, (0.6, 0, 0.8, 0))):
        scenes.key(pb, "rotation_quaternion", f, q)
char = scenes.armature("Char:Rig", ["L,R", "Spine"])
for pb in char.pose.bones:
    pb.rotation_mode = "QUATERNION"
    for f, q in ((1, (1, 0, 0, 0)), (10, (0.8, 0, 0.6, 0))):
        scenes.key(pb, "rotation_quaternion", f, q)
bpy.ops.wm.save_as_mainfile(filepath=out)
